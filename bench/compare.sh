#!/usr/bin/env bash
# Our benchmarks next to their references, timed back to back in one run:
# the authors' code at equal work in rounds alternating with ours (their
# medians also passed to `cargo bench -p ppo`, which prints the ratios),
# SB3's PPO in rounds alternating with our fast mode,
# PyTorch beside `cargo bench -p nn`, and the vectorised NumPy environment
# in rounds alternating with `cargo bench -p experiments --bench env`.
# COMPARE_ONLY=env runs the environment's comparison alone, COMPARE_ONLY=authors
# the rounds against the authors' code alone; AUTHORS_EPOCHS (default 4) sets
# how many epochs of their code each round times at each end.
#
#   bench/compare.sh VENV AUTHORS_SRC [OUT]
#
# VENV and AUTHORS_SRC are set up as in ../shared/bench/README.md (a venv with
# numpy, scipy, gymnasium and stable-baselines3; the authors' repository,
# jparras/robust_drl_navigation, unpacked). Everything runs on one thread,
# one thing at a time; run it while nothing else does. The whole output also
# goes to OUT (default bench/last-compare.txt), beginning with the CPU.
set -euo pipefail
venv=${1:?usage: bench/compare.sh VENV AUTHORS_SRC [OUT]}
authors=${2:?usage: bench/compare.sh VENV AUTHORS_SRC [OUT]}
out=${3:-bench/last-compare.txt}
here=$(cd "$(dirname "$0")/.." && pwd)
shared=$here/../shared/bench
py=$venv/bin/python
[ -x "$py" ] || { echo "no python at $py" >&2; exit 1; }
[ -f "$authors/ppo.py" ] || { echo "no authors' ppo.py in $authors" >&2; exit 1; }
[ -d "$shared" ] || { echo "no reference scripts in $shared" >&2; exit 1; }
cd "$here"
cargo bench -p ppo -p nn -p experiments --no-run >/dev/null 2>&1
only=${COMPARE_ONLY:-all}
# The median of three rounds.
middle() { printf '%s\n' "$@" | sort -n | sed -n 2p; }
{
  echo "# bench/compare.sh, $(date -u +%Y-%m-%dT%H:%MZ), $(git rev-parse --short HEAD)$(git diff --quiet || echo '+changes')"
  echo "# CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, flags:$(grep -m1 -o -w -e avx2 -e avx512f /proc/cpuinfo | sort -u | tr '\n' ' ')"
  echo
  if [ "$only" != env ]; then
  echo "## the authors' code at equal work (bench/authors_equal_work.py, ${AUTHORS_EPOCHS:-4} epochs each) and ours (PPO_BENCH_ONLY=authors), 3 alternating rounds"
  ratios_all=(); ratios_none=(); ratios_mean=(); authors_all=(); authors_none=()
  for round in 1 2 3; do
    authors_line=$("$py" bench/authors_equal_work.py "$authors" ${AUTHORS_EPOCHS:-4} 2>&1 | grep '^AUTHORS')
    all=$(sed -E 's/.*all 80\+80 steps ([0-9.]+).*/\1/' <<<"$authors_line")
    none=$(sed -E 's/.*0\+80 steps ([0-9.]+).*/\1/' <<<"$authors_line")
    ours_line=$(PPO_BENCH_ONLY=authors PPO_BENCH_REPEATS=3 cargo bench -q -p ppo --bench ppo 2>/dev/null | grep '^authors')
    read -r ours_all ours_none steps of < <(sed -E 's/.*all 80\+80 steps ([0-9.]+) s, 0\+80 steps ([0-9.]+) s, their average work ([0-9.]+) of ([0-9]+) .*/\1 \2 \3 \4/' <<<"$ours_line")
    # An epoch's time is linear in its policy steps, on both sides.
    read -r r_all r_none r_mean < <(awk -v a="$all" -v n="$none" -v oa="$ours_all" -v on="$ours_none" -v s="$steps" -v of="$of" \
      'BEGIN { printf "%.2f %.2f %.2f\n", a / oa, n / on, (n + (a - n) * s / of) / (on + (oa - on) * s / of) }')
    ratios_all+=("$r_all"); ratios_none+=("$r_none"); ratios_mean+=("$r_mean")
    authors_all+=("$all"); authors_none+=("$none")
    echo "round $round: the authors' code $all s (80+80 steps), $none s (0+80); ours $ours_all s, $ours_none s: ${r_all}x every policy step, ${r_none}x none, ${r_mean}x at their average of $steps"
  done
  echo "authors' protocol per epoch against their code, medians of the rounds: every policy step $(middle "${ratios_all[@]}")x, none $(middle "${ratios_none[@]}")x, at their average work $(middle "${ratios_mean[@]}")x"
  all=$(middle "${authors_all[@]}")
  none=$(middle "${authors_none[@]}")
  echo
  fi
  if [ "$only" = all ]; then
  echo "## SB3 (../shared/bench/bench_ppo.py, 10x1000_bs1000) and our fast mode, 3 alternating rounds"
  ratios=()
  for round in 1 2 3; do
    sb3_line=$(cd "$shared" && "$py" bench_ppo.py --iters 4 --threads 1 --configs 10x1000_bs1000 2>&1 | grep 'steady iter')
    sb3=$(sed -E 's/.*= +([0-9]+) steps\/s.*/\1/' <<<"$sb3_line")
    ours_line=$(PPO_BENCH_ONLY=minibatch cargo bench -q -p ppo --bench ppo 2>/dev/null | grep 'env steps/s')
    ours=$(sed -E 's/.*: ([0-9]+) env steps\/s.*/\1/' <<<"$ours_line")
    ratio=$(awk -v a="$ours" -v b="$sb3" 'BEGIN { printf "%.2f", a / b }')
    ratios+=("$ratio")
    echo "round $round: SB3 $sb3 steps/s, ours $ours env steps/s: ${ratio}x"
  done
  echo "minibatch mode including learning against SB3, median of the rounds: $(middle "${ratios[@]}")x"
  echo
  echo "## cargo bench -p ppo (REF_AUTHORS_ALL_S=$all REF_AUTHORS_NONE_S=$none; SB3 above)"
  REF_AUTHORS_ALL_S=$all REF_AUTHORS_NONE_S=$none \
    cargo bench -q -p ppo --bench ppo 2>/dev/null
  echo
  echo "## PyTorch (../shared/bench/bench_torch_mlp.py 1)"
  (cd "$shared" && "$py" bench_torch_mlp.py 1 2>&1 | tail -3)
  echo
  echo "## cargo bench -p nn"
  cargo bench -q -p nn --bench nn 2>/dev/null
  echo
  fi
  if [ "$only" != authors ]; then
  echo "## NumPy environment (../shared/bench/bench_env_step.py --dist constant) and ours with the baseline, 3 alternating rounds"
  swirl_ratios=()
  constant_ratios=()
  for round in 1 2 3; do
    numpy_lines=$(cd "$shared" && "$py" bench_env_step.py --dist constant 2>&1 | grep 'N=10000 ')
    ours_lines=$(cargo bench -q -p experiments --bench env -- swirl constant 2>/dev/null)
    for field in swirl constant; do
      numpy=$(grep "^\[$field\]" <<<"$numpy_lines" | sed -E 's/.*\(([0-9,]+) env-steps\/s.*/\1/' | tr -d ,)
      ours=$(awk -v f="$field" '$1 == f { printf "%d", $3 * 1e6 }' <<<"$ours_lines")
      ratio=$(awk -v a="$ours" -v b="$numpy" 'BEGIN { printf "%.2f", a / b }')
      echo "round $round, $field: NumPy $numpy env steps/s, ours $ours: ${ratio}x"
      if [ "$field" = swirl ]; then swirl_ratios+=("$ratio"); else constant_ratios+=("$ratio"); fi
    done
  done
  echo "environment with the baseline against NumPy, median of the rounds: swirl $(middle "${swirl_ratios[@]}")x, constant $(middle "${constant_ratios[@]}")x"
  echo
  echo "## cargo bench -p experiments --bench env"
  cargo bench -q -p experiments --bench env 2>/dev/null
  fi
} | tee "$out"
