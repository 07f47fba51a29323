"""Vector-env steps per second from Python: the Rust-backed
``UnderwaterNavVectorEnv`` against a pure NumPy batch of the same dynamics.

Both sides are stepped from Python, in the same run, under the paper's swirl,
at N = 1, 100 and 10000 environments, with the same pre-drawn action arrays
(``N × 2`` float32, components in [-2, 2], some exactly zero) handed in from
Python every step, and both do the same work per step:

- the action clipped to [-1, 1] per component and scaled to unit length (the
  zero vector heading along +x);
- eq. (1) under the swirl (``underwater_env.BatchedUnderwater.step`` of
  ``shared/bench/underwater_env.py`` with ``clip=False``: the reference NumPy
  implementation, unchanged);
- goal test (within 1 m after the step), time limit (101 steps), reward -1;
- same-step autoreset of the ended environments to fresh uniform starts
  (positions in [-10, 10], velocities in [-2, 2]), their final observations
  kept, as the Rust ``BatchEnv`` does;
- new observation, reward, terminated and truncated arrays returned.

Before timing, both are stepped from the same starts with the same actions
and their states compared, to show they are the same dynamics.

Usage (from the repository root, with the package installed):

    python python/bench/bench_vector.py [--reference-dir ../shared/bench] [--repeats 3]

This is a benchmark, not a test: it asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import underwater_nav
from underwater_nav import UnderwaterNavVectorEnv, _core

REPO = Path(__file__).resolve().parents[2]

# Steps per timed repetition, per N: about 0.2-1 s each on the machine of RESULTS.md.
STEPS = {1: 20000, 100: 5000, 10000: 300}


class NumpyBatchNav:
    """The same task as ``BatchEnv`` in NumPy, around the reference
    ``BatchedUnderwater`` (eq. 1 and the fields; no clipping of the state)."""

    def __init__(self, reference, n_envs: int, disturbance: str, seed: int) -> None:
        self.ref = reference
        self.n = n_envs
        self.rng = np.random.default_rng(seed)
        self.env = reference.BatchedUnderwater(self._starts(n_envs), disturbance, clip=False)
        self.steps = np.zeros(n_envs, dtype=np.int64)
        self.max_steps = 101
        self.goal_radius = 1.0
        self.final_obs = np.zeros((n_envs, 4))

    def _starts(self, k: int) -> np.ndarray:
        positions = self.rng.uniform(-10.0, 10.0, (k, 2))
        velocities = self.rng.uniform(-2.0, 2.0, (k, 2))
        return np.concatenate([positions, velocities], axis=1)

    def step(self, actions: np.ndarray):
        a = np.clip(actions.astype(np.float64), -1.0, 1.0)
        norm = np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1])
        zero = norm == 0.0
        safe = np.where(zero, 1.0, norm)
        c = np.where(zero, 1.0, a[:, 0] / safe)
        s = np.where(zero, 0.0, a[:, 1] / safe)
        new = self.env.step(c, s)
        self.steps += 1
        terminated = np.sqrt(new[:, 0] * new[:, 0] + new[:, 1] * new[:, 1]) <= self.goal_radius
        truncated = ~terminated & (self.steps >= self.max_steps)
        ended = terminated | truncated
        rewards = np.full(self.n, -1.0)
        if ended.any():
            self.final_obs[ended] = new[ended]
            self.env.s[ended] = self._starts(int(ended.sum()))
            self.steps[ended] = 0
        return self.env.s.copy(), rewards, terminated, truncated


def load_reference(directory: Path):
    sys.path.insert(0, str(directory))
    try:
        import underwater_env  # noqa: PLC0415  (the reference lives outside the repository)
    finally:
        sys.path.pop(0)
    return underwater_env


def action_pool(n_envs: int, count: int = 64) -> list[np.ndarray]:
    rng = np.random.default_rng(12345)
    pool = []
    for _ in range(count):
        actions = rng.uniform(-2.0, 2.0, (n_envs, 2)).astype(np.float32)
        actions[rng.random(n_envs) < 0.02] = 0.0
        pool.append(actions)
    return pool


def check_same_dynamics(reference) -> float:
    """Steps both from the same starts with the same actions (no episode ends
    in these steps from these starts) and returns the largest state gap."""
    n = 256
    ours = UnderwaterNavVectorEnv(n, "swirl", config={"goal_radius": 1e-9, "max_episode_steps": 1000})
    observations, _ = ours.reset(seed=1)
    theirs = NumpyBatchNav(reference, n, "swirl", seed=1)
    theirs.env.s = observations.copy()
    theirs.max_steps = 1000
    theirs.goal_radius = 1e-9
    worst = 0.0
    for actions in action_pool(n, 40):
        mine = ours.step(actions)
        other = theirs.step(actions)
        assert not mine[2].any() and not other[2].any()
        assert np.array_equal(mine[3], other[3])
        worst = max(worst, float(np.max(np.abs(mine[0] - other[0]))))
    return worst


def time_steps(step, pool: list[np.ndarray], steps: int, repeats: int) -> float:
    """The best seconds per step over `repeats` runs of `steps` steps."""
    best = float("inf")
    for _ in range(repeats):
        k = len(pool)
        start = time.perf_counter()
        for t in range(steps):
            step(pool[t % k])
        best = min(best, (time.perf_counter() - start) / steps)
    return best


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name:"):
                cpu = line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--reference-dir",
        type=Path,
        default=REPO.parent / "shared" / "bench",
        help="folder holding underwater_env.py (default: shared/bench beside the repository)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per case; the best is kept")
    args = parser.parse_args()
    reference = load_reference(args.reference_dir)

    print(f"date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}")
    print(f"machine: {machine()}, load average {os.getloadavg()[0]:.2f} at start")
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, "
        f"underwater-nav {importlib.metadata.version('underwater-nav')} from {Path(underwater_nav.__file__).parent}"
    )
    print(f"reference: {args.reference_dir / 'underwater_env.py'}")
    gap = check_same_dynamics(reference)
    print(f"same dynamics: 40 steps of 256 envs from the same starts, largest state difference {gap:.1e}")
    print()
    print("| N | NumPy reference (env-steps/s) | UnderwaterNavVectorEnv (env-steps/s) | speed-up | raw _core.BatchEnv.step (env-steps/s) |")
    print("|---:|---:|---:|---:|---:|")
    for n, steps in STEPS.items():
        pool = action_pool(n)
        numpy_env = NumpyBatchNav(reference, n, "swirl", seed=0)
        vector = UnderwaterNavVectorEnv(n, "swirl")
        vector.reset(seed=0)
        raw = _core.BatchEnv(vector.config, n, 0)
        t_numpy = time_steps(numpy_env.step, pool, steps, args.repeats)
        t_vector = time_steps(vector.step, pool, steps, args.repeats)
        t_raw = time_steps(raw.step, pool, steps, args.repeats)
        print(
            f"| {n} | {n / t_numpy:,.0f} | {n / t_vector:,.0f} | {t_numpy / t_vector:.1f}× | {n / t_raw:,.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
