"""What each memory puts in the observation, as `dynamics::Memory` defines it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from underwater_nav import UnderwaterNavEnv

START = (4.0, -2.0, 0.5, 1.0)


def unit_heading(action):
    """`dynamics::unit_heading` with limit 1, for actions of normal size."""
    ax, ay = (min(max(a, -1.0), 1.0) for a in action)
    norm = math.sqrt(ax * ax + ay * ay)
    return (1.0, 0.0) if norm == 0.0 else (ax / norm, ay / norm)


ACTIONS = [(0.3, -0.4), (-2.0, 0.5), (0.0, 0.0), (1.0, 1.0)]


def test_state_memory_is_the_previous_state():
    env = UnderwaterNavEnv("swirl", memory=True)
    observation, _ = env.reset(options={"start": START})
    assert observation.tolist() == list(START) * 2
    for action in ACTIONS:
        previous = observation[:4].copy()
        observation = env.step(action)[0]
        assert np.array_equal(observation[4:], previous)


def test_history_holds_states_and_executed_thrusts():
    env = UnderwaterNavEnv("swirl", memory={"history": 2})
    observation, _ = env.reset(options={"start": START})
    assert observation.tolist() == list(START) + (list(START) + [0.0, 0.0]) * 2
    for action in ACTIONS:
        previous = observation.copy()
        observation = env.step(action)[0]
        hx, hy = unit_heading(action)
        np.testing.assert_allclose(observation[4:10], list(previous[:4]) + [hx, hy], rtol=0, atol=1e-15)
        assert np.array_equal(observation[10:16], previous[4:10])


@pytest.mark.parametrize("disturbance", ["swirl", "current_v", "constant"])
def test_the_estimate_is_the_field_felt_on_the_last_step(disturbance):
    env = UnderwaterNavEnv(disturbance, memory="estimate")
    observation, _ = env.reset(options={"start": START})
    assert observation.tolist() == list(START) + [0.0, 0.0]
    for action in ACTIONS:
        x, y = observation[0], observation[1]
        observation = env.step(action)[0]
        np.testing.assert_allclose(observation[4:6], env.disturbance_at(x, y), rtol=0, atol=1e-12)
    assert np.abs(observation[4:6]).max() > 0.05
