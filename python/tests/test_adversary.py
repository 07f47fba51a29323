"""An adversary's entry point: pushes added to the field, disturbances in its
place, the single and the vector env alike, and the pushes of the Rust
trainers bit for bit (the committed attack on the baseline replays)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import underwater_nav
from underwater_nav import UnderwaterNavEnv, UnderwaterNavVectorEnv

from conftest import REPO

BASELINE_ATTACK = REPO / "results" / "quick" / "jobs" / "baseline-suite.json"
"""The quick profile's baseline job: its attack record holds the episode
lengths of the baseline on the paper's test starts under no push and under
the push straight away from the goal, from the Rust attack code."""


def estimate(observation: np.ndarray) -> np.ndarray:
    """The disturbance estimate of an observation under memory="estimate"."""
    return observation[4:6]


def test_a_disturbance_takes_the_fields_place_and_a_push_adds_to_it():
    rng = np.random.default_rng(0)
    swirl = UnderwaterNavEnv(disturbance="swirl", memory="estimate")
    still = UnderwaterNavEnv(disturbance="zero", memory="estimate")
    pushed = UnderwaterNavEnv(disturbance="swirl", memory="estimate")
    start = (3.0, -2.0, 0.1, 0.2)
    for env in (swirl, still, pushed):
        env.reset(options={"start": start})
    for _ in range(30):
        action = rng.uniform(-1.0, 1.0, 2)
        # Under the swirl with its disturbance replaced by none, the vehicle
        # moves as in still water, bit for bit.
        replaced, *_ = swirl.step(action, disturbance=(0.0, 0.0))
        calm, *_ = still.step(action)
        assert np.array_equal(replaced, calm)
        # A push adds to the swirl: the estimate the next observation holds
        # (measured from the velocities) is the swirl there plus the push.
        x, y = pushed.state[:2]
        push = rng.uniform(-0.5, 0.5, 2)
        field = np.array(pushed.disturbance_at(x, y))
        observation, *_ = pushed.step(action, push=push)
        assert np.allclose(estimate(observation), field + push, atol=1e-9), (
            estimate(observation),
            field + push,
        )


def test_a_zero_push_is_the_field_alone_and_a_push_in_still_water_is_that_disturbance():
    rng = np.random.default_rng(1)
    plain, zero_push = (UnderwaterNavEnv(disturbance="swirl") for _ in range(2))
    still_push, still_disturbance = (UnderwaterNavEnv(disturbance="zero") for _ in range(2))
    for env in (plain, zero_push, still_push, still_disturbance):
        env.reset(seed=7)
    for _ in range(40):
        action = rng.uniform(-2.0, 2.0, 2)
        push = rng.uniform(-0.5, 0.5, 2)
        a = plain.step(action)
        b = zero_push.step(action, push=(0.0, 0.0))
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
        c = still_push.step(action, push=push)
        d = still_disturbance.step(action, disturbance=push)
        assert np.array_equal(c[0], d[0]) and c[1:4] == d[1:4]
        for env, result in ((plain, a), (zero_push, b), (still_push, c), (still_disturbance, d)):
            if result[2] or result[3]:
                env.reset()


@pytest.mark.parametrize("keyword", ["pushes", "disturbances"])
def test_the_vector_env_is_pushed_as_each_env_alone(keyword):
    # `BatchEnv::step_with_added_disturbance` and `step_with_disturbance`
    # against `NavEnv`'s, row by row, across automatic resets.
    n = 6
    rng = np.random.default_rng(2)
    config = {"max_episode_steps": 15}
    vector = UnderwaterNavVectorEnv(n, disturbance="swirl", memory="estimate", config=config)
    singles = [
        UnderwaterNavEnv(disturbance="swirl", memory="estimate", config=config, stream=i) for i in range(n)
    ]
    observations, _ = vector.reset(seed=3)
    for env in singles:
        env.reset(seed=3)
    ended = 0
    for _ in range(50):
        actions = rng.uniform(-2.0, 2.0, (n, 2))
        pushes = underwater_nav.nature_pushes(rng.normal(size=(n, 2)))
        observations, rewards, terminated, truncated, infos = vector.step(actions, **{keyword: pushes})
        single = "push" if keyword == "pushes" else "disturbance"
        for i, env in enumerate(singles):
            observation, reward, term, trunc, _ = env.step(actions[i], **{single: pushes[i]})
            assert (term, trunc) == (terminated[i], truncated[i])
            if term or trunc:
                ended += 1
                assert np.array_equal(infos["final_obs"][i], observation)
                observation, _ = env.reset()
            assert np.array_equal(observations[i], observation)
    assert ended > n


def test_nature_push_is_the_papers_clip_and_scale():
    assert underwater_nav.nature_push((3.0, 0.0)) == (0.5, 0.0)
    # The zero action has no direction: along +x.
    assert underwater_nav.nature_push((0.0, 0.0)) == (0.5, 0.0)
    # Clipped first: (5, 0.5) to (1, 0.5) at budget 1.
    x, y = underwater_nav.nature_push((5.0, 0.5), budget=1.0)
    assert math.isclose(x, 2 / math.sqrt(5), rel_tol=1e-15) and math.isclose(y, 1 / math.sqrt(5), rel_tol=1e-15)
    rng = np.random.default_rng(4)
    actions = rng.normal(scale=3.0, size=(200, 2))
    pushes = underwater_nav.nature_pushes(actions)
    assert pushes.shape == (200, 2)
    assert np.allclose(np.hypot(pushes[:, 0], pushes[:, 1]), 0.5, rtol=1e-15)
    for action, push in zip(actions, pushes):
        assert underwater_nav.nature_push(action) == tuple(push)


def test_angle_push_is_measured_from_away_from_the_goal():
    x, y = underwater_nav.angle_push(0.0, 3.0, 4.0)
    assert math.isclose(x, 0.3, rel_tol=1e-15) and math.isclose(y, 0.4, rel_tol=1e-15)
    x, y = underwater_nav.angle_push(math.pi / 2, 3.0, 4.0, budget=1.0)
    assert math.isclose(x, -0.8, rel_tol=1e-15) and math.isclose(y, 0.6, rel_tol=1e-15)
    assert underwater_nav.angle_push(1.0, 0.0, 0.0) == (0.5 * math.cos(1.0), 0.5 * math.sin(1.0))
    rng = np.random.default_rng(5)
    angles = rng.uniform(-7.0, 7.0, 50)
    observations = rng.uniform(-10.0, 10.0, (50, 6))
    observations[3, :2] = 0.0
    pushes = underwater_nav.angle_pushes(angles, observations)
    for angle, observation, push in zip(angles, observations, pushes):
        assert underwater_nav.angle_push(angle, observation[0], observation[1]) == tuple(push)


def test_the_committed_attack_on_the_baseline_replays_from_python(paper_starts):
    # The Rust attack (`experiments::attack`) scores the vehicle on the
    # paper's test starts in still water, its push taking the field's place;
    # the analytic attacker pushes straight away from the goal. This pins the
    # env's own `disturbance=` entry point (test_attack.py replays the same
    # record through AttackerEnv).
    record = json.loads(BASELINE_ATTACK.read_text())["robustness"]["attack"]
    assert record["budget"] == underwater_nav.NATURE_BUDGET
    env = UnderwaterNavEnv(disturbance="zero")
    for name, attacked in (("none", False), ("analytic", True)):
        lengths, reached = [], []
        for start in paper_starts:
            observation, _ = env.reset(options={"start": start})
            for steps in range(1, 1000):
                action = underwater_nav.baseline_action(observation)
                if attacked:
                    push = underwater_nav.angle_push(0.0, observation[0], observation[1])
                    observation, _, terminated, truncated, _ = env.step(action, disturbance=push)
                else:
                    observation, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
            lengths.append(steps)
            reached.append(terminated)
        assert lengths == record[name]["lengths"], name
        assert reached == record[name]["reached"], name
    # The attack hurts: the analytic push lengthens the episodes.
    assert sum(record["analytic"]["lengths"]) > sum(record["none"]["lengths"])


def test_bad_pushes_are_refused_and_move_nothing():
    env = UnderwaterNavEnv(disturbance="swirl")
    env.reset(seed=0)
    state = env.state
    cases = [
        ({"push": (0.1, 0.2), "disturbance": (0.0, 0.0)}, "give push (added to the field) or disturbance"),
        ({"push": (0.1, 0.2, 0.3)}, "push holds 3 values, expected 2"),
        ({"disturbance": (math.nan, 0.0)}, "disturbance [NaN, 0.0] is not finite"),
        ({"push": (math.inf, 0.0)}, "push [inf, 0.0] is not finite"),
    ]
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
            env.step((1.0, 0.0), **kwargs)
        assert env.state == state and env.steps == 0
    vector = UnderwaterNavVectorEnv(3, disturbance="swirl")
    observations, _ = vector.reset(seed=0)
    bad = np.zeros((3, 2))
    bad[1, 0] = math.nan
    vector_cases = [
        ({"pushes": np.zeros((3, 2)), "disturbances": np.zeros((3, 2))}, "give pushes"),
        ({"pushes": np.zeros((2, 2))}, r"pushes have shape \[2, 2\], expected \(n_envs, 2\) = \(3, 2\)"),
        ({"disturbances": bad}, r"disturbances of environment 1 are not finite: \[NaN, 0\]"),
    ]
    for kwargs, message in vector_cases:
        with pytest.raises(ValueError, match=message):
            vector.step(np.zeros((3, 2)), **kwargs)
        assert np.array_equal(vector._batch.observations(), observations)
    for call, message in (
        (lambda: underwater_nav.nature_push((1.0, 0.0), budget=-1.0), "budget -1 must be finite and not negative"),
        (lambda: underwater_nav.nature_push((1.0, math.nan)), "is not two finite numbers"),
        (lambda: underwater_nav.nature_pushes(np.zeros((2, 3))), r"actions have shape \(2, 3\), expected \(n, 2\)"),
        (lambda: underwater_nav.angle_push(math.nan, 1.0, 1.0), "must be finite"),
        (lambda: underwater_nav.angle_pushes([0.0], np.zeros((2, 4))), "1 angles for observations of shape \\(2, 4\\)"),
        (lambda: underwater_nav.angle_pushes([0.0, math.inf], np.zeros((2, 4))), "row 1: angle inf"),
    ):
        with pytest.raises(ValueError, match=message):
            call()


def test_persistent_pushes_follow_the_pushes_slowly_from_each_episodes_first():
    # d_n = ρ d_{n-1} + (1 - ρ) push_n, the first step of an episode its push
    # itself (as rarl's test pins the Rust side), across the resets of a
    # vector env whose episodes end at different steps.
    rho = 0.75
    envs = underwater_nav.UnderwaterNavVectorEnv(3, "zero", config={"max_episode_steps": 4})
    observations, _ = envs.reset(seed=2)
    persist = underwater_nav.PersistentPushes(rho, 3)
    rng = np.random.default_rng(0)
    last = np.zeros((3, 2))
    firsts = 0
    for _ in range(12):
        steps = envs.steps()
        pushes = underwater_nav.angle_pushes(rng.uniform(-3.0, 3.0, 3), observations)
        disturbances = persist(pushes, steps)
        expected = np.where((steps == 0)[:, None], pushes, rho * last + (1.0 - rho) * pushes)
        assert np.array_equal(disturbances, expected)
        firsts += int(np.sum(steps == 0))
        last = disturbances
        observations, *_ = envs.step(np.tile([1.0, 0.0], (3, 1)), disturbances=disturbances)
    assert firsts >= 6  # every episode's first step was met, after resets too
    # No persistence: the pushes themselves.
    plain = underwater_nav.PersistentPushes(0.0, 3)
    pushes = rng.uniform(-0.5, 0.5, (3, 2))
    assert np.array_equal(plain(pushes, [1, 1, 1]), pushes)
    for bad, message in (
        (lambda: underwater_nav.PersistentPushes(1.0, 3), r"persistence must be in \[0, 1\), got 1.0"),
        (lambda: underwater_nav.PersistentPushes(0.5, 0), "num_envs must be a positive integer"),
        (lambda: underwater_nav.PersistentPushes(0.5, 3)(np.zeros((2, 2)), [0, 0]), "expected \\(n, 2\\), \\(n, 2\\) and \\(n,\\)"),
        (lambda: underwater_nav.PersistentPushes(0.5, 1)([[math.nan, 0.0]], [1]), "must be finite"),
    ):
        with pytest.raises(ValueError, match=message):
            bad()
