"""The attacker's environment: Gymnasium's checker, the analytic attacker
replaying the committed attack on the baseline, and a push on a field."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import underwater_nav
from conftest import REPO
from underwater_nav import AttackerEnv

BASELINE_ATTACK = REPO / "results" / "quick" / "jobs" / "baseline-suite.json"


def test_gymnasiums_checker_passes():
    env = gym.make(underwater_nav.ATTACKER_ENV_ID, vehicle_policy=underwater_nav.baseline_action).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    unexpected = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert not unexpected, unexpected


def test_the_analytic_attacker_replays_the_committed_attack_on_the_baseline(paper_starts):
    # Angle 0 every step is the Rust attack's analytic attacker; the
    # attacker's return is the vehicle's episode length.
    record = json.loads(BASELINE_ATTACK.read_text())["robustness"]["attack"]["analytic"]
    env = AttackerEnv(underwater_nav.baseline_action)
    lengths, reached = [], []
    for start in paper_starts:
        env.reset(options={"start": start})
        total, terminated, truncated = 0.0, False, False
        while not (terminated or truncated):
            _, reward, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
            total += reward
        lengths.append(int(total))
        reached.append(terminated)
    assert lengths == record["lengths"] and reached == record["reached"]


def mean_length(env, starts, act) -> float:
    """The mean episode length of `act(observation)` in `env` from `starts`."""
    total = 0
    for start in starts:
        observation, _ = env.reset(options={"start": start})
        terminated = truncated = False
        while not (terminated or truncated):
            observation, _, terminated, truncated, _ = env.step(act(observation))
            total += 1
    return total / len(starts)


def test_a_push_on_a_field_adds_to_it_and_a_worse_angle_hurts_more(paper_starts):
    # Under the swirl the attacker pushes on top of the field: pushing
    # towards the goal (action 1, half a turn) helps the vehicle, away (0)
    # hurts it, against the swirl alone.
    starts = paper_starts[:30]
    attacker = AttackerEnv(underwater_nav.baseline_action, disturbance="swirl")
    away = mean_length(attacker, starts, lambda _: [0.0])
    towards = mean_length(attacker, starts, lambda _: [1.0])
    plain = mean_length(underwater_nav.UnderwaterNavEnv(disturbance="swirl"), starts, underwater_nav.baseline_action)
    assert towards < plain < away, (towards, plain, away)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="vehicle_policy must be callable"):
        AttackerEnv("baseline")
    for budget in (-1.0, 1e9, float("nan")):
        with pytest.raises(ValueError, match=r"budget .* must be in \[0, 10.0\] \(the thrust is 1\)"):
            AttackerEnv(underwater_nav.baseline_action, budget=budget)
    env = AttackerEnv(underwater_nav.baseline_action)
    with pytest.raises(RuntimeError, match="call reset first"):
        env.step([0.0])
    env.reset(seed=0)
    for action in ([0.0, 1.0], [], [[0.1, 0.2]]):
        with pytest.raises(ValueError, match=r"the action is one number \(shape \(1,\)\)"):
            env.step(action)
    env.step(np.float64(0.25))  # one number, however it is held
    for action in ([np.nan], [np.inf], [1e308]):
        with pytest.raises(ValueError, match="AttackerEnv.step: the action must be a finite number"):
            env.step(action)


@pytest.mark.parametrize("fixture", ["ppo-swirl-seed0", "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0"])
def test_an_agent_is_attacked_in_still_water_whatever_its_training_field(paper_starts, fixture):
    """`AttackerEnv(agent)` replays the committed attack of the job that
    trained the agent, which scores it in still water: PPO trained on the
    swirl too, whose own environment holds the swirl."""
    agent = underwater_nav.Agent.load(REPO / "python" / "tests" / "fixtures" / f"{fixture}.json")
    record = json.loads((REPO / "results" / "quick" / "jobs" / f"{fixture}.json").read_text())
    record = record["robustness"]["attack"]["analytic"]
    env = AttackerEnv(agent)
    assert env.vehicle.config.label == "zero"
    assert env.vehicle.disturbance_at(5.0, 3.0) == (0.0, 0.0)
    lengths, reached = [], []
    for start in paper_starts:
        env.reset(options={"start": start})
        total, terminated, truncated = 0.0, False, False
        while not (terminated or truncated):
            _, reward, terminated, truncated, _ = env.step([0.0])
            total += reward
        lengths.append(int(total))
        reached.append(terminated)
    assert lengths == record["lengths"] and reached == record["reached"]
    # Under a field given, the agent's own environment under that field.
    on_swirl = AttackerEnv(agent, disturbance="swirl")
    assert on_swirl.vehicle.config.to_toml() == agent.config("swirl").to_toml()
