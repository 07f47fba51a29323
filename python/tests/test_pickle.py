"""Configs and agents pickle exactly, so that Gymnasium's AsyncVectorEnv
makes their environments in subprocesses; environments refuse any copy."""

from __future__ import annotations

import copy
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import underwater_nav
from conftest import REPO
from underwater_nav import Agent, AttackerEnv, UnderwaterNavEnv, UnderwaterNavVectorEnv, make_config

FIXTURES = REPO / "python" / "tests" / "fixtures"


def configs(tmp_path: Path):
    field = tmp_path / "gulf.toml"
    field.write_text('kind = "constant"\na = 0.123456789012345\nalpha = 2.0000000000000004\n')
    return [
        make_config("swirl"),
        make_config(["current_v", field], {"history": 3}),
        make_config(None, "estimate", {"prior": "compensator", "dt": 0.1 + 1e-17, "friction": 0.3}),
        make_config(config={"randomized_disturbance": {}}),
        Agent.load(FIXTURES / "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0.json").env_config,
    ]


def trajectory(config, steps: int = 30) -> np.ndarray:
    env = UnderwaterNavEnv(config=config)
    observation, _ = env.reset(seed=4)
    seen = [observation]
    for step in range(steps):
        observation, _, terminated, truncated, _ = env.step((np.cos(step), np.sin(step)))
        seen.append(observation)
        if terminated or truncated:
            break
    return np.array(seen)


def test_a_config_pickles_to_an_equal_config_that_flies_the_same(tmp_path):
    for config in configs(tmp_path):
        again = pickle.loads(pickle.dumps(config))
        assert again == config and hash(again) == hash(config)
        assert (again.to_toml(), again.label, again.obs_dim) == (config.to_toml(), config.label, config.obs_dim)
        assert np.array_equal(trajectory(again), trajectory(config))
    # Equality is by environment and label.
    assert make_config("swirl") == make_config("swirl") != make_config("current_h")
    assert make_config("swirl") != "swirl"
    assert len({make_config("swirl"), make_config("swirl"), make_config("zero")}) == 2
    # Equal configs hash equal, whatever the sign of a zero (which TOML
    # prints).
    plus = make_config({"kind": "swirl", "b": 0.5, "x0": 0.0, "y0": 1.0})
    minus = make_config({"kind": "swirl", "b": 0.5, "x0": -0.0, "y0": 1.0})
    assert plus == minus and hash(plus) == hash(minus) and len({plus, minus}) == 1
    assert plus.to_toml() != minus.to_toml()


def test_a_randomising_config_reads_back_from_its_toml():
    import tomllib

    config = make_config(config={"randomized_disturbance": {}})
    assert config.label == "randomized"
    table = tomllib.loads(config.to_toml())
    assert "disturbance" not in table
    again = make_config(config=table)
    assert again == config and again.label == "randomized"
    # A config of one field keeps its field (and its keys' order).
    swirl = make_config("swirl")
    assert swirl.to_toml().startswith("dt = ") and make_config(config=tomllib.loads(swirl.to_toml())) == swirl


def test_a_config_as_a_named_table_is_the_env_table_of_a_training_config(tmp_path):
    import tomllib

    # to_toml() writes the keys of `[env]`, whose fields and memories are
    # tables of their own: pasted under `[env]`, they were read as the
    # training config's own keys, and refused.
    for config in configs(tmp_path):
        as_env = tomllib.loads(config.to_toml("env"))
        assert list(as_env) == ["env"]
        assert as_env["env"] == tomllib.loads(config.to_toml())
        assert make_config(config=as_env["env"]) == make_config(config=tomllib.loads(config.to_toml()))
        # Beside a training config's other tables, it is one of them.
        training = tomllib.loads('algo = "ppo"\n' + config.to_toml("env") + "[ppo]\niterations = 1\n")
        assert set(training) == {"algo", "env", "ppo"}
    text = make_config("swirl", {"history": 3}).to_toml("env")
    assert "[env.disturbance]" in text and "[env.memory]" in text
    with pytest.raises(ValueError, match="`table` names the table"):
        make_config("swirl").to_toml("")


def test_a_config_as_a_dict_writes_as_json_and_makes_the_same_environment(tmp_path):
    import json

    from gymnasium.envs.registration import EnvSpec

    for config in configs(tmp_path):
        table = config.to_dict()
        # Plain values, through JSON and back, make an equal config.
        again = make_config(config=json.loads(json.dumps(table)))
        assert again == config and again.to_toml() == config.to_toml()
        # As `config`, it leaves an environment whose spec writes as JSON
        # (an EnvConfig does not) and makes the same environment again.
        env = gym.make("UnderwaterNav-v0", config=table)
        made = gym.make(EnvSpec.from_json(env.spec.to_json()))
        assert made.unwrapped.config == config
        flown = []
        for one in (env, made):
            seen = [one.reset(seed=11)[0]]
            seen += [one.step((np.cos(step), np.sin(step)))[0] for step in range(5)]
            flown.append(np.array(seen))
        assert np.array_equal(flown[0], flown[1])
        env.close()
        made.close()
    # A field read from a file is labelled by the file's name, which the
    # dict does not hold: the config it makes is labelled by the field's
    # kind, and makes the same environment.
    field = tmp_path / "gulf.toml"
    from_file = make_config(field)
    again = make_config(config=from_file.to_dict())
    assert (from_file.label, again.label) == ("gulf", "constant") and again != from_file
    assert again.to_toml() == from_file.to_toml() and np.array_equal(trajectory(again), trajectory(from_file))
    with pytest.raises(TypeError, match="EnvConfig is not JSON serializable"):
        gym.make("UnderwaterNav-v0", config=make_config("swirl")).spec.to_json()


def test_a_pickle_that_is_no_config_is_refused():
    rebuild, (json, label) = make_config("swirl").__reduce__()
    with pytest.raises(underwater_nav.ConfigError, match="a pickled EnvConfig"):
        rebuild(json[:-5], label)
    with pytest.raises(underwater_nav.ConfigError, match="dt"):
        rebuild(json.replace('"dt":0.1', '"dt":-1.0'), label)


@pytest.mark.parametrize("name", ["ppo-swirl-seed0", "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0"])
def test_an_agent_pickles_to_one_that_acts_the_same_bit_for_bit(name):
    agent = Agent.load(FIXTURES / f"{name}.json")
    again = pickle.loads(pickle.dumps(agent))
    observations = np.random.default_rng(0).normal(size=(64, agent.obs_dim)) * 5
    assert np.array_equal(again.act(observations), agent.act(observations))
    assert again.env_config == agent.env_config and again.path == agent.path
    for key, value in agent.parameters().items():
        assert np.array_equal(again.parameters()[key], value), key
    # A pickle edited into nonsense is refused as a file's agent would be.
    rebuild, (weights, env, path) = agent._agent.__reduce__()
    with pytest.raises(underwater_nav.AgentError, match="a pickled Agent"):
        rebuild(weights[:100], env, path)


def test_async_vector_envs_of_a_config_and_of_an_attacker_run_in_subprocesses():
    agent = Agent.load(FIXTURES / "ppo-swirl-seed0.json")
    actions = np.full((2, 2), 0.3, dtype=np.float32)
    made = {}
    for mode in ("sync", "async"):
        kwargs = {"vector_kwargs": {"context": "spawn"}} if mode == "async" else {}
        envs = gym.make_vec(underwater_nav.ENV_ID, num_envs=2, vectorization_mode=mode, config=agent.env_config, **kwargs)
        observations, _ = envs.reset(seed=1)
        made[mode] = [observations] + [envs.step(actions)[0] for _ in range(3)]
        envs.close()
        attackers = gym.make_vec(
            underwater_nav.ATTACKER_ENV_ID, num_envs=2, vectorization_mode=mode, vehicle_policy=agent, **kwargs
        )
        observations, _ = attackers.reset(seed=1)
        made[mode] += [observations] + [attackers.step(np.zeros((2, 1), dtype=np.float32))[0] for _ in range(3)]
        attackers.close()
    for sync, asynchronous in zip(made["sync"], made["async"]):
        assert np.array_equal(sync, asynchronous)


def test_an_environment_refuses_a_copy_that_would_share_its_simulator():
    for env in (
        UnderwaterNavEnv("swirl"),
        UnderwaterNavVectorEnv(2, "swirl"),
        AttackerEnv(underwater_nav.baseline_action),
    ):
        with pytest.raises(TypeError, match=f"{type(env).__name__} cannot be copied"):
            copy.copy(env)
        with pytest.raises(TypeError):
            copy.deepcopy(env)
