"""Bad input refused before it does harm: a batch too large to allocate, a
refused reset that would have wiped the episode, pushes and budgets beyond
their bounds, NumPy seeds, a controller's vehicle, malformed job results
and suites, arrays of the wrong number of dimensions; and what deep-copies
so that Gymnasium keeps a spec (an `EnvConfig`, an `Agent`)."""

from __future__ import annotations

import copy
import json
import math
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import underwater_nav
from conftest import REPO
from underwater_nav import (
    Agent,
    AttackerEnv,
    PersistentPushes,
    UnderwaterNavEnv,
    UnderwaterNavVectorEnv,
    make_config,
)
from underwater_nav.suite import Suite, committed_lengths

FIXTURES = REPO / "python" / "tests" / "fixtures"
PPO = FIXTURES / "ppo-swirl-seed0.json"
PROMOTED = FIXTURES / "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0.json"
"""An agent whose environment is not the default one: a prior (the turning
swirl controller) reading three steps of history it does not observe."""


def exact(text: str) -> str:
    """``text`` as a regular expression matching itself."""
    return re.escape(text)


# --- 1. num_envs -------------------------------------------------------------


@pytest.mark.parametrize("num_envs", [1_000_001, 2**70, np.int64(10**12)])
def test_num_envs_is_bounded_before_anything_is_allocated(num_envs):
    message = f"num_envs must be a positive integer, at most 1000000, got {num_envs!r}"
    with pytest.raises(ValueError, match=exact(message)):
        UnderwaterNavVectorEnv(num_envs)
    with pytest.raises(ValueError, match=exact(message)):
        PersistentPushes(0.5, num_envs)
    if num_envs < 2**64:
        with pytest.raises(ValueError, match=exact(f"BatchEnv: n_envs must be at most 1000000, got {num_envs}")):
            underwater_nav._core.BatchEnv(make_config(), int(num_envs), 0)
    # As many as a suite has starts: each is evaluated in one batch.
    assert underwater_nav.vector.MAX_ENVS == underwater_nav.suite.MAX_STARTS == 1_000_000


# --- 2. a refused reset --------------------------------------------------------


@pytest.mark.parametrize(
    ("start", "message"),
    [((math.nan, 0.0, 0.0, 0.0), "is not finite"), ((1e4, 0.0, 0.0, 0.0), "is out of range")],
)
def test_a_refused_start_with_a_seed_changes_nothing(start, message):
    env, twin = UnderwaterNavEnv("swirl"), UnderwaterNavEnv("swirl")
    for e in (env, twin):
        e.reset(seed=0)
        e.step((1.0, 0.0))
    seeded = env.np_random_seed
    with pytest.raises(ValueError, match=message):
        env.reset(seed=5, options={"start": start})
    assert (env.state, env.steps) == (twin.state, twin.steps)
    # The episode runs on, and the RNG draws the next start as it would have.
    assert np.array_equal(env.step((1.0, 0.0))[0], twin.step((1.0, 0.0))[0])
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(seed=7, options={"bogus": 1})
    assert env.np_random_seed == seeded  # Gymnasium's RNG is not re-seeded either
    assert np.array_equal(env.reset()[0], twin.reset()[0])
    # A good start with a seed still re-seeds without drawing.
    env.reset(seed=5, options={"start": (1.0, 2.0, 0.0, 0.0)})
    assert np.array_equal(env.reset()[0], UnderwaterNavEnv("swirl").reset(seed=5)[0])


# --- 3. bounds on pushes and budgets -------------------------------------------


def test_pushes_beyond_a_fields_strength_are_refused_and_move_nothing():
    env = UnderwaterNavEnv("swirl", memory="estimate")
    env.reset(seed=0)
    state = env.state
    for kwargs, message in (
        ({"push": (1.7e308, 1.7e308)}, "NavEnv::step: push [1.7e308, 1.7e308] must be at most 100 in size per component"),
        ({"disturbance": (1e40, 0.0)}, "NavEnv::step: disturbance [1e40, 0.0] must be at most 100 in size"),
        ({"push": (0.0, -100.5)}, "push [0.0, -100.5] must be at most 100"),
    ):
        with pytest.raises(ValueError, match=exact(message)):
            env.step((1.0, 0.0), **kwargs)
        assert env.state == state and env.steps == 0
    observation, *_ = env.step((1.0, 0.0), push=(100.0, -100.0))  # the bound itself is a push
    assert np.all(np.isfinite(observation))
    vector = UnderwaterNavVectorEnv(3, "swirl")
    observations, _ = vector.reset(seed=0)
    strong = np.zeros((3, 2))
    strong[2] = (0.0, 1e300)
    for keyword in ("pushes", "disturbances"):
        with pytest.raises(ValueError, match=exact(f"BatchEnv::step: {keyword} of environment 2 [0.0, 1e300] must be at most 100")):
            vector.step(np.zeros((3, 2)), **{keyword: strong})
        assert np.array_equal(vector._batch.observations(), observations)
    persist = PersistentPushes(0.5, 3)
    with pytest.raises(ValueError, match=exact("persistent_pushes: push of row 2 [0.0, 1e300] must be at most 100")):
        persist(strong, [0, 0, 0])


@pytest.mark.parametrize(("budget", "value"), [(10.5, "10.5"), (1.7e308, "1.7e308"), (-1.0, "-1"), (math.inf, "inf")])
def test_a_budget_beyond_the_attackers_bound_is_refused(budget, value):
    calls = {
        "nature_push": lambda: underwater_nav.nature_push((1.0, 0.0), budget=budget),
        "nature_pushes": lambda: underwater_nav.nature_pushes(np.ones((2, 2)), budget=budget),
        "angle_push": lambda: underwater_nav.angle_push(0.0, 1.0, 1.0, budget=budget),
        "angle_pushes": lambda: underwater_nav.angle_pushes(np.zeros(2), np.ones((2, 4)), budget=budget),
    }
    for name, call in calls.items():
        message = f"{name}: budget {value} must be finite and not negative, and at most 10 (ten times the thrust"
        with pytest.raises(ValueError, match=exact(message)):
            call()
    assert underwater_nav.attack.MAX_BUDGET == 10.0
    assert math.hypot(*underwater_nav.nature_push((1.0, 0.0), budget=10.0)) == 10.0


# --- 4. an attacker against an agent --------------------------------------------


def test_an_attacker_against_an_agent_puts_it_in_its_own_environment():
    agent = Agent.load(PROMOTED)
    attacker = AttackerEnv(agent)
    explicit = AttackerEnv(agent, config=agent.env_config)
    assert attacker.vehicle.config.to_toml() == explicit.vehicle.config.to_toml()
    assert 'prior = "intercept_swirl_turning"' in attacker.vehicle.config.to_toml()
    for env in (attacker, explicit):
        env.reset(seed=3)
    for _ in range(5):
        assert np.array_equal(attacker.step([0.25])[0], explicit.step([0.25])[0])
    # Given a memory or config, the attacker's environment is that one, with
    # a warning when the agent's actions mean something else there.
    with pytest.warns(UserWarning, match="trained with memory = \\{'history': 3\\}, prior = "):
        assert "prior" not in AttackerEnv(agent, memory="state").vehicle.config.to_toml()


# --- 5. seeds ----------------------------------------------------------------


def test_numpy_seeds_are_seeds_and_a_negative_seed_is_a_value_error():
    for make in (lambda: UnderwaterNavEnv("swirl"), lambda: AttackerEnv(underwater_nav.baseline_action)):
        env = make()
        assert np.array_equal(env.reset(seed=np.int64(3))[0], env.reset(seed=3)[0])
        assert env.np_random_seed == 3 and type(env.np_random_seed) is int
        assert np.array_equal(env.reset(seed=np.uint64(2**64 - 1))[0], env.reset(seed=2**64 - 1)[0])
        for seed, message in ((-1, "seed must be in [0, 2**64), got -1"), (3.0, "seed must be a non-negative integer, got 3.0")):
            with pytest.raises(ValueError, match=exact(message)):
                env.reset(seed=seed)
        start = {"start": (1.0, 2.0, 0.0, 0.0)}
        assert np.array_equal(env.reset(seed=np.int64(4), options=start)[0], env.reset(seed=4, options=start)[0])


# --- 6. a controller's vehicle --------------------------------------------------


def history_observation() -> np.ndarray:
    env = UnderwaterNavEnv("swirl", memory={"history": 3})
    observation, _ = env.reset(seed=0)
    for _ in range(4):
        observation = env.step((0.3, 0.2))[0]
    return observation


ESTIMATE = [1.0, 2.0, 0.0, 0.0, 0.1, 0.1]
PLANNERS = {
    "intercept_action": (underwater_nav.intercept_action, ESTIMATE),
    "intercept_path_action": (underwater_nav.intercept_path_action, None),
    "intercept_swirl_action": (underwater_nav.intercept_swirl_action, None),
    "intercept_swirl_turning_action": (underwater_nav.intercept_swirl_turning_action, None),
}
BAD_VEHICLES = [
    ({"friction": -1.0}, "friction must be in [0, 100] per second, got -1"),
    ({"friction": 100.5}, "friction must be in [0, 100] per second, got 100.5"),
    ({"dt": 1e300}, "dt must be in (0, 10] seconds, got 1e300"),
    ({"goal_radius": 1e300}, "goal_radius must be in (0, 10000] metres, got 1e300"),
    ({"max_episode_steps": 0}, "max_episode_steps must be in 1..=1000000, got 0"),
    ({"max_episode_steps": -1}, "max_episode_steps must be in 1..=1000000, got -1"),
    ({"max_episode_steps": 2**32}, "max_episode_steps must be in 1..=1000000, got 4294967296"),
    ({"max_episode_steps": 2**70}, f"max_episode_steps must be in 1..=1000000, got {2**70}"),
    ({"max_episode_steps": 1_000_001}, "max_episode_steps must be in 1..=1000000, got 1000001"),
    ({"max_episode_steps": 1.5}, "max_episode_steps must be an integer, got 1.5"),
    ({"max_episode_steps": True}, "max_episode_steps must be an integer, got True"),
    ({"max_episode_steps": "101"}, "max_episode_steps must be an integer, got '101'"),
]


@pytest.mark.parametrize("name", list(PLANNERS))
@pytest.mark.parametrize(("kwargs", "message"), BAD_VEHICLES)
def test_a_planning_controller_checks_its_vehicle_as_a_config_is_checked(name, kwargs, message):
    controller, observation = PLANNERS[name]
    observation = history_observation() if observation is None else observation
    with pytest.raises(ValueError, match=exact(f"{name}: {message}")):
        controller(observation, **kwargs)


@pytest.mark.parametrize("name", list(PLANNERS))
def test_a_planning_controller_takes_any_integer_its_config_would(name):
    controller, observation = PLANNERS[name]
    observation = history_observation() if observation is None else observation
    assert controller(observation, max_episode_steps=np.int64(50)) == controller(observation, max_episode_steps=50)
    assert controller(observation) == controller(observation, max_episode_steps=101)
    assert controller(observation, friction=0.0) == controller(observation, friction=0.0)


def test_the_compensator_checks_its_friction():
    for friction, value in ((-1.0, "-1"), (1e300, "1e300")):
        with pytest.raises(ValueError, match=exact(f"compensator_action: friction must be in [0, 100] per second, got {value}")):
            underwater_nav.compensator_action(ESTIMATE, friction=friction)
    # The controller takes no Δ, which does not enter it: every friction an
    # environment takes is taken (one of 100 needs Δ ≤ 0.02 s there, and
    # was refused here under the paper's 0.1 s).
    for friction in (20.0, 100.0):
        hx, hy = underwater_nav.compensator_action(ESTIMATE, friction=friction)
        assert abs(hx * hx + hy * hy - 1.0) < 1e-12
    env = underwater_nav.UnderwaterNavEnv(
        "swirl", memory="estimate", config={"dt": 0.02, "friction": 100.0, "prior": "compensator"}
    )
    env.reset(seed=0)
    observation, *_ = env.step((0.0, 0.0))
    assert underwater_nav.compensator_action(observation, friction=100.0)


# --- 7. committed job results -----------------------------------------------------


def suite_record(*entries) -> dict:
    return {"robustness": {"suite": list(entries)}}


def entry(field="a", lengths=(5, 101), reached=(True, False), **extra) -> dict:
    return {"field": field, "deterministic": {"lengths": list(lengths), "reached": list(reached)}, **extra}


MALFORMED = [
    (suite_record({"deterministic": {"lengths": [1], "reached": [True]}}), "`robustness.suite[0]` names no field"),
    (suite_record({"field": "a"}), "field `a`: `deterministic` must hold `lengths` and `reached`, got None"),
    (suite_record({"field": "a", "deterministic": {"lengths": [1]}}), "field `a`: `deterministic` must hold `lengths` and `reached`"),
    (suite_record(entry(lengths=["x"], reached=[True])), "field `a`: `deterministic`: `lengths[0]` must be a number of steps in 1..=1000000, got 'x'"),
    (suite_record(entry(lengths=[1.7], reached=[True])), "`lengths[0]` must be a number of steps in 1..=1000000, got 1.7"),
    (suite_record(entry(lengths=[-5], reached=[True])), "`lengths[0]` must be a number of steps in 1..=1000000, got -5"),
    (suite_record(entry(lengths=[0], reached=[True])), "`lengths[0]` must be a number of steps in 1..=1000000, got 0"),
    (suite_record(entry(lengths=[2**70], reached=[True])), f"`lengths[0]` must be a number of steps in 1..=1000000, got {2**70}"),
    (suite_record(entry(lengths=[True], reached=[True])), "`lengths[0]` must be a number of steps in 1..=1000000, got True"),
    (suite_record(entry(lengths=[3, 4], reached=["no", ""])), "`reached[0]` must be true or false, got 'no'"),
    (suite_record(entry(lengths=[3, 4], reached=[True, 1])), "`reached[1]` must be true or false, got 1"),
    (suite_record(entry(lengths=[1, 2, 3], reached=[True])), "field `a`: `deterministic` holds 3 lengths and 1 arrivals"),
    (suite_record(entry(lengths=[], reached=[])), "holds 0 lengths and 0 arrivals"),
    (suite_record(entry(lengths=[5, 101], reached=[False, False])), "an episode that ended after 5 steps without reaching the goal, beside one of 101 steps"),
    (suite_record(entry(lengths=[200, 101], reached=[True, False])), "ended after 101 steps without reaching the goal, beside one of 200"),
    (suite_record(entry(lengths=[1], reached=[True]), entry(lengths=[99], reached=[True])), "field `a` is listed twice in `robustness.suite`"),
    ({"robustness": {"suite": {"a": 1}}}, "no suite record in this job result (`robustness.suite` is a dict, not a list)"),
    ({"robustness": {"suite": None}}, "no suite record"),
]


@pytest.mark.parametrize(("record", "message"), MALFORMED)
def test_a_malformed_job_result_is_refused_naming_the_file_and_the_field(tmp_path, record, message):
    path = tmp_path / "job.json"
    path.write_text(json.dumps(record))
    with pytest.raises(ValueError, match=exact(message)) as info:
        committed_lengths(path)
    assert str(info.value).startswith(f"{path}: ")


def test_a_key_given_twice_in_a_job_result_is_refused(tmp_path):
    path = tmp_path / "job.json"
    path.write_text(
        '{"robustness": {"suite": [{"field": "a", "deterministic": {"lengths": [1], "lengths": [7], "reached": [true]}}]}}'
    )
    with pytest.raises(ValueError, match=exact(f"{path}: key `lengths` given twice in one object")):
        committed_lengths(path)
    path.write_text('{"robustness": {"suite": [{"field": "a", "deterministic": {"lengths": [7], "reached": [true]}}]}}')
    assert committed_lengths(path)["a"].lengths.tolist() == [7]


def test_every_committed_job_result_reads():
    read = 0
    for path in sorted(REPO.glob("results/*/jobs/*.json")):
        record = json.loads(path.read_text())
        if not isinstance(record.get("robustness"), dict) or not record["robustness"].get("suite"):
            continue
        for actions in ("deterministic", "stochastic"):
            outcomes = committed_lengths(path, actions)
            assert len(outcomes) == len(record["robustness"]["suite"])
        read += 1
    assert read >= 10


# --- 8. a suite's fields -----------------------------------------------------------


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ([("a\n", "swirl")], "field 1: `name` must be letters, digits, -, _ or ., got 'a\\n'"),
        ([("a", None)], "field `a`: the disturbance is None"),
        ([("a", "swirl"), ("b", Path("f.toml"))], "field `b`: unknown disturbance `f.toml`"),
    ],
)
def test_a_suite_names_its_fields_whole_and_never_files(tmp_path, monkeypatch, fields, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "f.toml").write_text('kind = "swirl"\nb = 0.5\nx0 = 5.0\ny0 = 1.0\n')  # a field a path would read
    with pytest.raises(ValueError, match=exact(message)):
        Suite("x", fields, 1, 5)
    (tmp_path / "s.toml").write_text(
        'name = "x"\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = "a\\n"\ndisturbance = "swirl"\n'
    )
    with pytest.raises(ValueError, match=exact("s.toml: field 1: `name` must be letters")):
        Suite.load(tmp_path / "s.toml")


# --- 9. deep copies, and Gymnasium's spec ------------------------------------------


def made(*args, **kwargs):
    """``gym.make(*args, **kwargs)``, its spec, and the warnings that said
    the spec could not be copied (the wrappers copy it when it is read)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make(*args, **kwargs)
        spec = env.spec
    return env, spec, [str(w.message) for w in caught if "copying the environment spec" in str(w.message)]


def test_an_env_config_and_an_agent_copy_as_themselves():
    agent = Agent.load(PPO)
    config = agent.env_config
    assert copy.copy(config) is config and copy.deepcopy(config) is config
    assert copy.copy(agent) is agent and copy.deepcopy(agent) is agent
    assert copy.deepcopy({"config": config})["config"] is config


def test_gymnasium_keeps_the_spec_of_an_agents_environment_and_of_an_attacker_against_it():
    agent = Agent.load(PROMOTED)
    for args, kwargs in (
        (("UnderwaterNav-v0",), {"config": agent.env_config}),
        (("UnderwaterNavAttacker-v0",), {"vehicle_policy": agent}),
    ):
        env, spec, complaints = made(*args, **kwargs)
        assert complaints == [] and spec is not None, complaints
        again, spec_again, complaints = made(spec)
        assert complaints == [] and spec_again is not None, complaints
        assert env.unwrapped.observation_space == again.unwrapped.observation_space
        first, _ = env.reset(seed=1)
        assert np.array_equal(first, again.reset(seed=1)[0])
        action = np.zeros(env.action_space.shape, dtype=np.float32)
        assert np.array_equal(env.step(action)[0], again.step(action)[0])


# --- 10. the number of dimensions ----------------------------------------------------


def test_arrays_of_the_wrong_number_of_dimensions_are_value_errors_naming_the_argument():
    env = UnderwaterNavEnv("swirl")
    env.reset(seed=0)
    vector = UnderwaterNavVectorEnv(3, "swirl")
    vector.reset(seed=0)
    persist = PersistentPushes(0.5, 3)
    cases = [
        (lambda: env.step((1.0, 0.0), push=np.zeros((1, 2))), "NavEnv::step: push has shape (1, 2), expected two numbers, shape (2,)"),
        (lambda: env.step((1.0, 0.0), disturbance=0.5), "NavEnv::step: disturbance has shape (), expected two numbers, shape (2,)"),
        (lambda: vector.step(np.zeros((3, 2)), pushes=np.zeros(6)), "BatchEnv::step: pushes have shape [6], expected (n_envs, 2) = (3, 2)"),
        (lambda: vector.step(np.zeros((3, 2)), disturbances=np.zeros((3, 2, 1))), "disturbances have shape [3, 2, 1], expected (n_envs, 2) = (3, 2)"),
        (lambda: underwater_nav.baseline_actions(np.zeros(4)), "baseline_actions: observations have shape (4,), expected (n, obs_dim ≥ 2)"),
        (lambda: underwater_nav.nature_pushes(np.zeros(2)), "nature_pushes: actions have shape (2,), expected (n, 2)"),
        (lambda: underwater_nav.nature_pushes(np.zeros((1, 1, 2))), "nature_pushes: actions have shape (1, 1, 2), expected (n, 2)"),
        (lambda: underwater_nav.angle_pushes([0.0], np.ones(4)), "angle_pushes: observations have shape (4,), expected (n, obs_dim)"),
        (lambda: persist(np.ones(6), [0, 0, 0]), "persistent_pushes: last [3, 2], pushes [6] and first [3]; expected (n, 2), (n, 2) and (n,)"),
    ]
    for call, message in cases:
        with pytest.raises(ValueError, match=exact(message)):
            call()
    assert env.steps == 0 and vector.steps().tolist() == [0, 0, 0]


# --- 11. the rest ------------------------------------------------------------------


def test_angles_and_actions_keep_their_shape():
    observations = np.ones((4, 4))
    with pytest.raises(ValueError, match=exact("angle_pushes: angles have shape (2, 2), expected one angle per row")):
        underwater_nav.angle_pushes(np.zeros((2, 2)), observations)
    with pytest.raises(ValueError, match=exact("angle_pushes: angles have shape (), expected")):
        underwater_nav.angle_pushes(0.0, observations[:1])
    # A batch of one-number actions, (n, 1), is one angle a row.
    angles = np.linspace(-1.0, 1.0, 4)
    assert np.array_equal(underwater_nav.angle_pushes(angles[:, None], observations), underwater_nav.angle_pushes(angles, observations))
    with pytest.raises(ValueError, match=exact("nature_push: action has shape (2, 1), expected two numbers, shape (2,)")):
        underwater_nav.nature_push(np.array([[1.0], [0.0]]))


@pytest.mark.parametrize(
    "steps", [[0.5, 1.0, 0.0], [-1, 1, 0], ["0", "1", "0"], [[0, 1, 0]], 0, [True, False, True]]
)
def test_persistent_pushes_take_step_counts(steps):
    persist = PersistentPushes(0.5, 3)
    with pytest.raises(ValueError, match=exact("steps must be each environment's steps so far (envs.steps()), non-negative integers of shape (num_envs,) = (3,)")):
        persist(np.ones((3, 2)), steps)
    assert np.array_equal(persist.last, np.zeros((3, 2)))
    assert np.array_equal(persist(np.ones((3, 2)), np.array([0, 1, 2], dtype=np.uint32)), [[1.0, 1.0], [0.5, 0.5], [0.5, 0.5]])


def test_numpy_bools_in_a_config_are_bools():
    base = {"prior": "compensator", "residual_scale": 0.5}
    numpy_config = make_config("swirl", "estimate", {**base, "observe_memory": np.bool_(False)})
    python_config = make_config("swirl", "estimate", {**base, "observe_memory": False})
    assert numpy_config.to_toml() == python_config.to_toml() and numpy_config.obs_dim == 4
    assert make_config(memory=np.bool_(True)).memory == "state"
    assert make_config(memory=np.bool_(False)).memory == "none"


def test_an_argument_that_is_no_real_number_is_refused_naming_it():
    observation = np.zeros(22)
    calls = [
        (lambda v: underwater_nav.AttackerEnv(underwater_nav.baseline_action, budget=v), "budget"),
        (lambda v: underwater_nav.nature_push((0.1, 0.2), budget=v), "budget"),
        (lambda v: underwater_nav.angle_push(v, 1.0, 2.0), "angle"),
        (lambda v: underwater_nav.compensator_action(observation[:6], friction=v), "friction"),
        (lambda v: underwater_nav.intercept_action(observation[:6], dt=v), "dt"),
        (lambda v: underwater_nav.PersistentPushes(v, 2), "persistence"),
    ]
    for call, name in calls:
        for value in (None, "0.5", 1j):
            with pytest.raises(TypeError, match=f"{name} must be a real number, got "):
                call(value)
    # Numbers of any kind are numbers.
    assert underwater_nav.angle_push(np.float32(0.0), 3, np.int64(4)) == underwater_nav.angle_push(0.0, 3.0, 4.0)


def test_a_seed_or_count_that_is_no_whole_number_is_refused_naming_it():
    config = make_config()
    with pytest.raises(ValueError, match=r"EnvConfig.sample_starts: seed must be an integer in \[0, 2\*\*64\), got -1"):
        config.sample_starts(-1, 3)
    with pytest.raises(ValueError, match=r"EnvConfig.sample_starts: count must be an integer in \[0, 2\*\*64\), got -3"):
        config.sample_starts(0, -3)
    for bad in (True, np.True_, 1.5, "3"):
        with pytest.raises(TypeError, match="EnvConfig.sample_starts: count must be a non-negative integer"):
            config.sample_starts(0, bad)
    assert np.array_equal(config.sample_starts(np.uint64(5), np.int64(3)), config.sample_starts(5, 3))
    loaded = underwater_nav.Agent.load(REPO / "python" / "tests" / "fixtures" / "ppo-swirl-seed0.json")
    with pytest.raises(ValueError, match=r"Sampler: seed must be an integer in \[0, 2\*\*64\), got -1"):
        underwater_nav.Sampler(loaded, -1)
    observations = np.zeros((3, 4))
    assert np.array_equal(
        underwater_nav.Sampler(loaded).act(observations),
        underwater_nav.Sampler(loaded, underwater_nav.EVAL_NOISE_SEED).act(observations),
    )


def test_a_config_that_is_not_a_dict_is_refused_naming_it():
    for config in ([("dt", 0.1)], "dt = 0.1", 3):
        with pytest.raises(TypeError, match=r"config must be a dict of the EnvConfig's keys \(or an EnvConfig\), got a "):
            make_config(config=config)


@pytest.mark.parametrize(
    "function",
    [
        underwater_nav.baseline_action,
        underwater_nav.compensator_action,
        underwater_nav.intercept_action,
        underwater_nav.intercept_path_action,
        underwater_nav.intercept_swirl_action,
        underwater_nav.intercept_swirl_turning_action,
    ],
)
@pytest.mark.parametrize(
    "observation",
    [np.zeros((2, 22)), np.zeros(22, dtype=complex), np.array(["1"] * 22), np.zeros(1), 3.0],
)
def test_a_controller_takes_one_observation_of_real_numbers(function, observation):
    # A batch, complex or text values gave TypeErrors naming nothing.
    with pytest.raises(ValueError, match=rf"{function.__name__}: expected one observation, a 1-D array"):
        function(observation)
