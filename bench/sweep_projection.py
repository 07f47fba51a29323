#!/usr/bin/env python3
"""Project the paper sweep's wall time on 2 threads from measured iterations.

Usage:
    python3 bench/sweep_projection.py --runs runs/paper \
        --quiet ppo-current_h-seed7,ppo-constant-seed7 [--quiet ...]

Every training iteration of the paper profile logs its rollout and update
seconds and its number of policy steps (the KL early stop makes that number,
and with it the cost, vary from 80 down to 1). The jobs named by `--quiet`
ran two at a time with nothing else on the machine; from their iterations
this script fits the cost of one player's iteration as
`seconds = a + b * policy_steps` (least squares), one line for PPO's jobs
and one for robust training's (whose phases cost more: two players' networks
share the caches), then applies that cost to the logged policy steps of
every job in `--runs` (both players of a robust job), which gives each
job's training time as if it had run on a quiet machine beside a second
job. A job without a finished log (not yet run)
takes the mean of the finished jobs of its method. Each job adds the
evaluation seconds measured between its summary and its result file. The
shards are then scheduled as `reproduce --shard K/10 --threads 2` runs them
(jobs in profile order, each to the first free thread) and their makespans
summed.

Only the standard library; the numbers it prints are what the README quotes.
"""

import argparse
import csv
import glob
import os
import statistics

FIELDS = ["swirl", "current_v", "current_h", "constant"]
SEEDS = list(range(10))
ITERATIONS = 2000


def profile_jobs():
    """The paper profile's 70 jobs in `sweep::jobs` order."""
    jobs = [f"ppo-{f}-seed{s}" for f in FIELDS for s in SEEDS]
    jobs += [f"robust_memory-seed{s}" for s in SEEDS]
    jobs += [f"robust-seed{s}" for s in SEEDS]
    for method in ["baseline", "oracle"]:
        jobs += [f"{method}-suite"] + [f"{method}-{f}" for f in FIELDS]
    return jobs


def learned(job):
    """Whether a job trains (the baseline's and the oracle's take seconds)."""
    return not job.startswith(("baseline", "oracle"))


def logs(runs, job):
    """Each player's logged iterations as (seconds, policy_steps) lists."""
    players = []
    for path in sorted(glob.glob(os.path.join(runs, job, "log_*.csv"))):
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        players.append(
            [
                (
                    float(r["rollout_seconds"]) + float(r["update_seconds"]),
                    int(r["policy_steps"]),
                )
                for r in rows
            ]
        )
    return players


def fit(points):
    """Least-squares line through (policy_steps, seconds)."""
    xs = [p for _, p in points]
    ys = [t for t, _ in points]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    b = sxy / sxx
    return my - b * mx, b


def schedule(durations, threads=2):
    """Makespan of list scheduling in order onto `threads` workers."""
    free = [0.0] * threads
    for d in durations:
        i = free.index(min(free))
        free[i] += d
    return max(free)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/paper")
    parser.add_argument("--results", default="results/paper/jobs")
    parser.add_argument("--quiet", action="append", required=True,
                        help="comma-separated jobs measured two at a time on a quiet machine")
    args = parser.parse_args()

    quiet = [j for group in args.quiet for j in group.split(",") if j]
    kind = lambda job: "ppo" if job.startswith("ppo-") else "robust"
    lines = {}
    for k in ["ppo", "robust"]:
        points = []
        for job in (j for j in quiet if kind(j) == k):
            for player in logs(args.runs, job):
                if len(player) != ITERATIONS:
                    raise SystemExit(f"{job}: {len(player)} iterations logged, not {ITERATIONS}")
                points += player
        if not points:
            raise SystemExit(f"--quiet names no finished {k} job")
        lines[k] = fit(points)
        a, b = lines[k]
        print(f"{k}: fit over {len(points)} quiet player iterations: "
              f"seconds = {a:.4f} + {b:.5f} * policy_steps")
    cost = lambda job, players: sum(
        lines[kind(job)][0] + lines[kind(job)][1] * p for player in players for _, p in player
    )
    for job in quiet:
        players = logs(args.runs, job)
        measured = sum(t for player in players for t, _ in player)
        print(f"  {job}: measured {measured / 60:.1f} min, model {cost(job, players) / 60:.1f} min")

    jobs = profile_jobs()
    train = {}
    evaluation = []
    for job in jobs:
        players = logs(args.runs, job)
        if players and all(len(p) == ITERATIONS for p in players):
            train[job] = cost(job, players)
            summary = os.path.join(args.runs, job, "summary.json")
            result = os.path.join(args.results, job + ".json")
            if os.path.exists(summary) and os.path.exists(result):
                gap = os.path.getmtime(result) - os.path.getmtime(summary)
                if 0 <= gap < 600:
                    evaluation.append(gap)
    method = lambda job: job.rsplit("-seed", 1)[0].split("-")[0]
    by_method = {}
    for job, t in train.items():
        by_method.setdefault(method(job), []).append(t)
    evaluate = statistics.median(evaluation) if evaluation else 0.0
    print(f"jobs with a finished log: {len(train)}; evaluation per learned job "
          f"(median of {len(evaluation)}): {evaluate:.1f} s")
    for m, ts in sorted(by_method.items()):
        print(f"  {m}: {len(ts)} jobs, modelled training {min(ts) / 60:.1f}-"
              f"{max(ts) / 60:.1f} min, mean {statistics.fmean(ts) / 60:.1f}")

    total = 0.0
    for k in range(10):
        shard = jobs[k::10]
        durations = []
        for job in shard:
            if not learned(job):
                durations.append(0.0)
            elif job in train:
                durations.append(train[job] + evaluate)
            else:
                durations.append(statistics.fmean(by_method[method(job)]) + evaluate)
        span = schedule(durations)
        measured = sum(1 for j in shard if j in train)
        print(f"shard {k + 1:2d}: {span / 60:5.1f} min ({measured} of "
              f"{sum(1 for j in shard if learned(j))} "
              "learned jobs from their own logs)")
        total += span
    print(f"projected sweep on 2 threads, quiet machine: {total / 3600:.2f} h "
          "(baseline and oracle jobs not counted: seconds each)")


if __name__ == "__main__":
    main()
