"""Score policies on the held-out suite from Python, beside the committed
agents of the Rust sweep, and under a hand-written attacker.

Run from the repository root after ``pip install ./python``:

    python python/examples/robustness.py
    python python/examples/robustness.py --profile quick --suite configs/heldout.toml
    python python/examples/robustness.py --agent runs/quick/ppo-swirl-seed0   # a trained agent, run here

It prints, per field family and in all, the mean steps behind the oracle
on the suite's 40 fields (100 starts each, mean actions) of:

- the paper's baseline and the compensating controller, run here;
- each trained agent given with ``--agent`` (a run directory of ``cargo
  xtask train`` or ``reproduce``, or its checkpoint), run here in its own
  environment (``underwater_nav.Agent``);
- the committed agents of ``results/<profile>/jobs/`` (every seed of PPO
  trained on the swirl, the paper's robust training and the promoted
  method), read from their job results;

then the baseline in still water from the paper's test starts with no push
and with a push of length 0.5 straight away from the goal (the Rust
attack's analytic attacker), through ``step(action, disturbance=...)``.
Replace ``baseline_actions`` by your policy to put it in the table.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

import underwater_nav
from underwater_nav.suite import Outcomes, Suite, committed_lengths, first_episodes, steps_behind

REPO = Path(__file__).resolve().parents[2]


def family(field: str) -> str:
    """A suite field's family: its name without the number."""
    return field.rsplit("-", 1)[0]


def summary(behind: dict[str, float]) -> str:
    """Mean steps behind the oracle per family and in all, as one line."""
    families: dict[str, list[float]] = {}
    for field, gap in behind.items():
        families.setdefault(family(field), []).append(gap)
    parts = [f"{name} {np.mean(gaps):6.2f}" for name, gaps in families.items()]
    return "  ".join(parts) + f"  | all {np.mean(list(behind.values())):6.2f}"


def compensator_actions(observations: np.ndarray) -> np.ndarray:
    """The compensating controller for a batch (its observation holds the
    disturbance estimate: memory="estimate")."""
    return np.array([underwater_nav.compensator_action(o) for o in observations])


def seeds_of(jobs: Path, method: str) -> list[dict[str, Outcomes]]:
    """The suite records of every committed seed of ``method``."""
    return [committed_lengths(path) for path in sorted(jobs.glob(f"{method}-seed*.json"))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="quick", help="results/<profile>/jobs holds the committed agents")
    parser.add_argument("--suite", default=str(REPO / "configs" / "heldout.toml"))
    parser.add_argument(
        "--agent", action="append", default=[], metavar="DIR_OR_FILE", help="a trained agent to run (repeatable)"
    )
    args = parser.parse_args()
    jobs = REPO / "results" / args.profile / "jobs"
    suite = Suite.load(args.suite)
    oracle = committed_lengths(jobs / "oracle-suite.json")
    print(f"suite {suite.name}: {len(suite.fields)} fields x {suite.start_count} starts; steps behind the oracle")
    rows = [
        ("baseline (run here)", suite.evaluate(underwater_nav.baseline_actions)),
        ("compensator (run here)", suite.evaluate(compensator_actions, memory="estimate")),
    ]
    for path in args.agent:
        rows.append((f"{Path(path).stem} (run here)", suite.evaluate(underwater_nav.Agent.load(path))))
    for label, outcomes in rows:
        print(f"{label:36s} {summary(steps_behind(outcomes, oracle))}")
    for method, label in (
        ("ppo-swirl", "PPO on the swirl"),
        ("robust", "robust (paper)"),
        ("robust_memory", "robust, memory (paper)"),
        ("rarl_angle_swirl_turning_clipped_blind_sixteenth", "turning residual (promoted)"),
    ):
        for seed, outcomes in enumerate(seeds_of(jobs, method)):
            print(f"{label + f', seed {seed}':36s} {summary(steps_behind(outcomes, oracle))}")

    starts_path = REPO / "crates" / "experiments" / "data" / "paper_test_starts.csv"
    with starts_path.open() as file:
        starts = np.array([[float(r[k]) for k in ("x", "y", "vx", "vy")] for r in csv.DictReader(file)])
    envs = underwater_nav.UnderwaterNavVectorEnv(len(starts), disturbance="zero")
    calm = first_episodes(envs, starts, lambda obs, _: envs.step(underwater_nav.baseline_actions(obs)))
    pushed = first_episodes(
        envs,
        starts,
        lambda obs, _: envs.step(
            underwater_nav.baseline_actions(obs),
            disturbances=underwater_nav.angle_pushes(np.zeros(len(obs)), obs),
        ),
    )
    for label, outcome in (("no push", calm), ("pushed away from the goal", pushed)):
        print(f"baseline in still water, {label}: mean length {outcome.mean_length:.2f} steps")


if __name__ == "__main__":
    main()
