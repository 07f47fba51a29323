"""The compensating and intercepting controllers from Python, on the
authors' 100 test starts: the scores the Rust evaluation committed for them
(results/ablation/jobs/compensator-*.json, intercept-*.json,
intercept_path-*.json, intercept_swirl-*.json and
intercept_swirl_turning-*.json), to every digit shown, and the
`prior="compensator"`, `prior="intercept"`, `prior="intercept_path"`,
`prior="intercept_swirl"` and `prior="intercept_swirl_turning"`
environments flying them when the action is zero."""

from __future__ import annotations

import pytest

from test_baseline import PAPER_GAMMA, mean_std
from underwater_nav import (
    UnderwaterNavEnv,
    compensator_action,
    intercept_action,
    intercept_path_action,
    intercept_swirl_action,
    intercept_swirl_turning_action,
)

# results/ablation/README.md, "Compensating controller, d̂", "Intercepting
# controller, d̂" and "Intercepting controller, d̂ along the path", mean
# actions: discounted return, mean ± population std, and the episodes that
# reach the goal.
RUST_SCORES = {
    "compensator": {
        "swirl": ("-65.657 ± 24.37", 94),
        "current_v": ("-63.045 ± 23.58", 84),
        "current_h": ("-62.340 ± 23.58", 86),
        "constant": ("-57.321 ± 18.40", 100),
    },
    "intercept": {
        "swirl": ("-65.547 ± 24.44", 91),
        "current_v": ("-63.184 ± 23.96", 85),
        "current_h": ("-62.130 ± 23.89", 85),
        "constant": ("-57.301 ± 18.42", 100),
    },
    "intercept_path": {
        "swirl": ("-65.230 ± 24.19", 95),
        "current_v": ("-62.569 ± 23.41", 87),
        "current_h": ("-62.141 ± 23.75", 85),
        "constant": ("-57.301 ± 18.42", 100),
    },
    "intercept_swirl": {
        "swirl": ("-64.278 ± 23.51", 95),
        "current_v": ("-62.579 ± 23.42", 87),
        "current_h": ("-62.141 ± 23.75", 85),
        "constant": ("-57.301 ± 18.42", 100),
    },
    "intercept_swirl_turning": {
        "swirl": ("-63.812 ± 23.18", 96),
        "current_v": ("-62.579 ± 23.42", 87),
        "current_h": ("-62.141 ± 23.75", 85),
        "constant": ("-57.301 ± 18.42", 100),
    },
}
# Each controller's action function, by the name of its prior.
ACTIONS = {
    "compensator": compensator_action,
    "intercept": intercept_action,
    "intercept_path": intercept_path_action,
    "intercept_swirl": intercept_swirl_action,
    "intercept_swirl_turning": intercept_swirl_turning_action,
}
# The controllers an environment can fly as its prior: all of them.
PRIORS = list(ACTIONS)
# The memory each reads: the estimate, or three steps of history.
MEMORY = {
    "compensator": "estimate",
    "intercept": "estimate",
    "intercept_path": {"history": 3},
    "intercept_swirl": {"history": 3},
    "intercept_swirl_turning": {"history": 3},
}


def run(env: UnderwaterNavEnv, start, act) -> tuple[int, bool, float, list]:
    """One episode from `start` under `act(observation)`: length, reached,
    discounted return and the observations."""
    observation, _ = env.reset(options={"start": start})
    length, discounted, seen = 0, 0.0, [observation]
    while True:
        observation, reward, terminated, truncated, _ = env.step(act(observation))
        length += 1
        discounted += PAPER_GAMMA ** (length - 1) * reward
        seen.append(observation)
        if terminated or truncated:
            return length, bool(terminated), discounted, seen


@pytest.mark.parametrize(
    "controller, disturbance",
    [(c, d) for c, scores in RUST_SCORES.items() for d in scores],
)
def test_the_controller_scores_what_the_rust_evaluation_committed(controller, disturbance, paper_starts):
    env = UnderwaterNavEnv(disturbance=disturbance, memory=MEMORY[controller])
    episodes = [run(env, start, ACTIONS[controller]) for start in paper_starts]
    mean, std = mean_std([e[2] for e in episodes])
    row, reached = RUST_SCORES[controller][disturbance]
    assert f"{mean:.3f} ± {std:.2f}" == row
    assert sum(1 for e in episodes if e[1]) == reached


@pytest.mark.parametrize("controller", PRIORS)
def test_a_zero_action_under_the_prior_flies_the_controller(controller, paper_starts):
    memory = MEMORY[controller]
    plain = UnderwaterNavEnv(disturbance="swirl", memory=memory)
    prior = UnderwaterNavEnv(disturbance="swirl", memory=memory, config={"prior": controller})
    for start in paper_starts[:20]:
        flown = run(plain, start, ACTIONS[controller])
        zero = run(prior, start, lambda _: (0.0, 0.0))
        assert flown[:3] == zero[:3]
        assert all((a == b).all() for a, b in zip(flown[3], zero[3]))


@pytest.mark.parametrize("controller", list(ACTIONS))
def test_the_controller_needs_the_estimate(controller):
    missing = "no three steps of history" if MEMORY[controller] != "estimate" else "no disturbance estimate"
    with pytest.raises(ValueError, match=missing):
        ACTIONS[controller]([1.0, 2.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="memory"):
        UnderwaterNavEnv(disturbance="swirl", config={"prior": controller})


def test_an_unknown_prior_is_refused_by_name():
    with pytest.raises(ValueError, match="unknown prior `pid`"):
        UnderwaterNavEnv(disturbance="swirl", memory="estimate", config={"prior": "pid"})


def test_the_intercepting_controller_refuses_a_vehicle_it_cannot_plan_for():
    estimate_observation = [1.0, 2.0, 0.0, 0.0, 0.1, 0.1]
    with pytest.raises(ValueError, match="goal_radius .* must be positive"):
        intercept_action(estimate_observation, goal_radius=0.0)
    with pytest.raises(ValueError, match="dt NaN is not finite"):
        intercept_action(estimate_observation, dt=float("nan"))


def test_a_residual_scale_weighs_the_action_and_needs_a_prior(paper_starts):
    # residual_scale = 0.25 flies the controller plus a quarter of the
    # action: what an action a quarter as long flies at weight 1.
    base = {"prior": "compensator"}
    scaled = UnderwaterNavEnv(disturbance="current_v", memory="estimate", config={**base, "residual_scale": 0.25})
    plain = UnderwaterNavEnv(disturbance="current_v", memory="estimate", config=base)
    for start in paper_starts[:5]:
        a = run(scaled, start, lambda _: (0.4, -0.8))
        b = run(plain, start, lambda _: (0.1, -0.2))
        assert a[:3] == b[:3]
        assert all((x == y).all() for x, y in zip(a[3], b[3]))
    with pytest.raises(ValueError, match="residual_scale.*without a prior"):
        UnderwaterNavEnv(disturbance="swirl", memory="estimate", config={"residual_scale": 0.5})
    with pytest.raises(ValueError, match=r"residual_scale.*\(0, 10\]"):
        UnderwaterNavEnv(disturbance="swirl", memory="estimate", config={**base, "residual_scale": 0.0})


def test_a_memory_kept_from_the_observation_still_steers_the_prior(paper_starts):
    # observe_memory = False: the same flight as with the estimate observed,
    # the observation s_n alone.
    base = {"prior": "compensator"}
    blind = UnderwaterNavEnv(disturbance="current_h", memory="estimate", config={**base, "observe_memory": False})
    seeing = UnderwaterNavEnv(disturbance="current_h", memory="estimate", config=base)
    assert blind.observation_space.shape == (4,) and seeing.observation_space.shape == (6,)
    for start in paper_starts[:5]:
        a = run(blind, start, lambda _: (0.3, -0.1))
        b = run(seeing, start, lambda _: (0.3, -0.1))
        assert a[:3] == b[:3]
        assert all((x == y[:4]).all() for x, y in zip(a[3], b[3]))
    with pytest.raises(ValueError, match="observe_memory.*without a prior"):
        UnderwaterNavEnv(disturbance="swirl", memory="estimate", config={"observe_memory": False})


def test_replan_every_spaces_the_swirl_plans_and_is_checked(paper_starts):
    # replan_every = 16 follows a plan made under a swirl for 16 steps: a
    # different flight from planning every step on some starts, and every
    # start still reaches the goal where planning every step does (the Rust
    # tests hold it to the path its search flew).
    base = {"prior": "intercept_swirl_turning"}
    every_step = UnderwaterNavEnv(disturbance="swirl", memory={"history": 3}, config=base)
    spaced = UnderwaterNavEnv(
        disturbance="swirl", memory={"history": 3}, config={**base, "replan_every": 16}
    )
    differ = 0
    for start in paper_starts[:20]:
        a = run(every_step, start, lambda _: (0.0, 0.0))
        b = run(spaced, start, lambda _: (0.0, 0.0))
        differ += any((x != y).any() for x, y in zip(a[3], b[3])) or a[0] != b[0]
        assert b[1] or not a[1]
    assert differ >= 5
    with pytest.raises(ValueError, match=r"replan_every.*1\.\.=101"):
        UnderwaterNavEnv(disturbance="swirl", memory={"history": 3}, config={**base, "replan_every": 0})
    with pytest.raises(ValueError, match="replan_on_misfit.*replan_every = 1"):
        UnderwaterNavEnv(disturbance="swirl", memory={"history": 3}, config={**base, "replan_on_misfit": True})
    with pytest.raises(ValueError, match="replan_every.*intercept_swirl"):
        UnderwaterNavEnv(
            disturbance="swirl", memory={"history": 3}, config={"prior": "intercept_path", "replan_every": 4}
        )
