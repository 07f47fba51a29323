"""The golden trajectories of `crates/dynamics/tests/data/`, replayed from
Python: every state bit for bit, and the episode ends where they end."""

from __future__ import annotations

import csv
import math

import pytest

from conftest import GOLDEN_DIR
from underwater_nav import UnderwaterNavEnv

# The same fields as `golden_fields` in crates/dynamics/tests/env.rs.
GOLDEN_FIELDS = {
    "zero": "zero",
    "swirl": "swirl",
    "current_v": "current_v",
    "current_h": "current_h",
    "constant": "constant",
    "sum": ["swirl", "current_h"],
}


def golden_action(t: int, x: float, y: float) -> tuple[float, float]:
    """`golden_action` of crates/dynamics/tests/env.rs: towards the goal plus
    a wobble beyond [−1, 1], and the zero action every seventh step."""
    if t % 7 == 3:
        return (0.0, 0.0)
    return (-x + 3.0 * math.sin(0.9 * t), -y + 3.0 * math.cos(0.5 * t))


@pytest.mark.parametrize("name", list(GOLDEN_FIELDS))
def test_golden_trajectories_bit_for_bit(name):
    with (GOLDEN_DIR / f"golden_{name}.csv").open() as file:
        rows = list(csv.DictReader(file))
    env = UnderwaterNavEnv(disturbance=GOLDEN_FIELDS[name])
    cases = sorted({int(r["case"]) for r in rows})
    assert cases == [0, 1, 2]
    for case in cases:
        trajectory = [r for r in rows if int(r["case"]) == case]
        start = tuple(float(trajectory[0][k]) for k in ("x", "y", "vx", "vy"))
        observation, _ = env.reset(options={"start": start})
        for row in trajectory[1:]:
            action = golden_action(env.steps, observation[0], observation[1])
            observation, _, terminated, truncated, _ = env.step(action)
            assert int(row["step"]) == env.steps
            expected = [float(row[k]) for k in ("x", "y", "vx", "vy")]
            assert observation.tolist() == expected, f"{name} case {case} step {row['step']}"
            assert (terminated, truncated) == (row["terminated"] == "true", row["truncated"] == "true")
        assert terminated or truncated, f"{name} case {case}: the golden file ends before the episode"
