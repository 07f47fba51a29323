"""Gymnasium's own checker on the environment, for every memory variant."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import underwater_nav
from underwater_nav import UnderwaterNavEnv

# Every memory the Rust `dynamics::Memory` has, with its observation size.
MEMORIES = [
    (False, 4),
    ("none", 4),
    (True, 8),
    ("state", 8),
    ("estimate", 6),
    ("state_action", 10),
    ({"history": 1}, 10),
    ({"history": 3}, 22),
    ({"history": underwater_nav.MAX_HISTORY}, 4 + 6 * underwater_nav.MAX_HISTORY),
]

# The only warnings the checker may give: the observation is unbounded
# (the simulator does not clip the state), which it says for low and high.
ALLOWED = ("space minimum value is -infinity", "space maximum value is infinity")


def run_checker(env: gym.Env, skip_render_check: bool = True) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=skip_render_check)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ALLOWED)]
    assert not unexpected, unexpected


@pytest.mark.parametrize(("memory", "obs_dim"), MEMORIES)
def test_check_env_passes_for_every_memory(memory, obs_dim):
    env = UnderwaterNavEnv(disturbance="swirl", memory=memory)
    assert env.observation_space.shape == (obs_dim,)
    assert env.config.obs_dim == obs_dim
    run_checker(env)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_check_env_passes_through_gym_make(dtype):
    env = gym.make(underwater_nav.ENV_ID, disturbance="current_h", memory="estimate", dtype=dtype)
    assert env.spec.id == "UnderwaterNav-v0"
    run_checker(env.unwrapped)
    observation, _ = env.reset(seed=3)
    assert observation.dtype == dtype
    assert observation in env.observation_space


def test_check_env_passes_under_domain_randomisation():
    env = UnderwaterNavEnv(memory="estimate", config={"randomized_disturbance": {}})
    run_checker(env)


def test_spaces_are_the_rust_ones():
    env = UnderwaterNavEnv()
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    assert env.observation_space.dtype == np.float64
    assert np.all(np.isinf(env.observation_space.low)) and np.all(np.isinf(env.observation_space.high))


def test_a_render_mode_not_supported_is_refused_as_an_argument_sb3_then_leaves_out():
    # SB3's make_vec_env(env_id) and PPO("MlpPolicy", env_id) ask for
    # render_mode="rgb_array" and, on a TypeError alone, make the
    # environment again without it; a ValueError stopped them. The single
    # env, the attacker and the vector env render rgb_array
    # (test_render.py), and "human" none of them (Gymnasium's make shows
    # the rgb_array frames for it, through pygame's HumanRendering).
    from underwater_nav import AttackerEnv, UnderwaterNavVectorEnv, baseline_action

    refused = [
        (lambda **kw: UnderwaterNavEnv("swirl", **kw), "human"),
        (lambda **kw: AttackerEnv(baseline_action, "swirl", **kw), "human"),
        (lambda **kw: UnderwaterNavVectorEnv(2, "swirl", **kw), "human"),
    ]
    for make, mode in refused:
        with pytest.raises(TypeError, match=f"render_mode '{mode}' is not supported"):
            make(render_mode=mode)
        make(render_mode=None).close()
    for env_id in ("UnderwaterNav-v0", "UnderwaterNavAttacker-v0"):
        kwargs = {"disturbance": "swirl"}
        if env_id == "UnderwaterNavAttacker-v0":
            kwargs["vehicle_policy"] = baseline_action
        env = gym.make(env_id, render_mode="rgb_array", **kwargs)
        assert env.render_mode == "rgb_array"
        observation, _ = env.reset(seed=0)
        assert env.observation_space.contains(observation)
        env.close()
