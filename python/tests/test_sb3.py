"""``underwater_nav.sb3``: SB3's ``VecEnv`` over the Rust batch, step for
step SB3's own ``DummyVecEnv`` of single environments, and SB3's PPO
learns on it. Skipped where stable-baselines3 is not installed (CI does
not install torch); without it, importing the module says what it needs."""

from __future__ import annotations

import importlib
import importlib.util
import subprocess
import sys

import numpy as np
import pytest

from underwater_nav import UnderwaterNavEnv, baseline_action


def test_without_sb3_the_module_says_what_it_needs(tmp_path):
    if importlib.util.find_spec("stable_baselines3") is not None:
        pytest.skip("stable-baselines3 is installed")
    # From outside the source tree, so that the installed package is imported.
    result = subprocess.run(
        [sys.executable, "-c", "import underwater_nav.sb3"], capture_output=True, text=True, timeout=60, cwd=tmp_path
    )
    assert result.returncode == 1
    assert "underwater_nav.sb3 needs stable-baselines3 (pip install stable-baselines3)" in result.stderr


def test_the_vec_env_steps_as_sb3s_dummy_vec_env_of_single_envs():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from underwater_nav.sb3 import UnderwaterNavSB3VecEnv

    n, seed = 4, 21
    kwargs = {"disturbance": "swirl", "memory": "estimate", "config": {"max_episode_steps": 60, "goal_radius": 2.0}}
    ours = UnderwaterNavSB3VecEnv(n, **kwargs, seed=seed)
    theirs = DummyVecEnv([lambda i=i: UnderwaterNavEnv(**kwargs, dtype=np.float32, stream=i) for i in range(n)])
    # SB3 seeds environment i with seed + i; the batch takes one seed and
    # gives environment i its stream i: the single envs are seeded alike.
    theirs.seed(seed)
    theirs._seeds = [seed] * n
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    assert np.array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(2)
    endings = truncations = 0
    # Reset again, unseeded: each environment goes on from its RNG.
    observations = ours.reset()
    assert np.array_equal(observations, theirs.reset())
    for _ in range(300):
        # Mostly the baseline's heading, so that some episodes reach the goal.
        actions = np.array([baseline_action(o) for o in observations], dtype=np.float32)
        actions[rng.random(n) < 0.3] = rng.uniform(-1.0, 1.0, 2)
        obs_a, rewards_a, dones_a, infos_a = ours.step(actions)
        obs_b, rewards_b, dones_b, infos_b = theirs.step(actions)
        assert obs_a.dtype == np.float32 and rewards_a.dtype == np.float32
        assert np.array_equal(obs_a, obs_b) and np.array_equal(rewards_a, rewards_b)
        assert np.array_equal(dones_a, dones_b)
        for a, b in zip(infos_a, infos_b):
            # The same keys (the time limit told in every environment's).
            assert a.keys() == b.keys()
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if "terminal_observation" in b:
                assert np.array_equal(a["terminal_observation"], b["terminal_observation"])
            truncations += b["TimeLimit.truncated"]
        endings += int(dones_b.sum())
        observations = obs_a
    assert endings > n and 0 < truncations < endings
    assert np.array_equal(ours.reset(), theirs.reset())
    # SB3's seed convention, told: every environment gets the seed.
    assert ours.seed(5) == [5] * n
    ours.close()


def test_sb3s_per_environment_calls_reach_the_batch_or_are_refused():
    pytest.importorskip("stable_baselines3")
    from underwater_nav.sb3 import UnderwaterNavSB3VecEnv

    venv = UnderwaterNavSB3VecEnv(3, disturbance="swirl", seed=0)
    venv.reset()
    for _ in range(3):
        venv.step(np.ones((3, 2), dtype=np.float32))
    # One environment's spaces, as DummyVecEnv's get_attr gives them.
    assert venv.get_attr("observation_space")[0].shape == (4,)
    assert venv.get_attr("action_space", indices=[2])[0].shape == (2,)
    with pytest.raises(IndexError, match="environment 5 is not among the 3"):
        venv.get_attr("render_mode", indices=5)
    # A reset of one environment through env_method reset them all, three
    # times over: refused for a subset, done once for all.
    with pytest.raises(ValueError, match="reaches every environment at once"):
        venv.env_method("reset", indices=[1])
    assert np.array_equal(venv.vector.steps(), [3, 3, 3])
    finished = venv.env_method("episodes_finished")
    assert len(finished) == 3 and all(np.array_equal(f, [0, 0, 0]) for f in finished)
    with pytest.raises(ValueError, match="reaches every environment at once"):
        venv.set_attr("colour", 1, indices=0)
    with pytest.raises(ValueError, match="render_mode is fixed"):
        venv.set_attr("render_mode", "rgb_array")
    with pytest.warns(UserWarning, match="assumes it is `rgb_array`"):
        assert venv.get_images() == [None, None, None]
    # VecVideoRecorder reads the frame rate from here (30 fps without it).
    assert venv.metadata["render_fps"] == 10


def test_sb3s_ppo_trains_on_it_and_its_render_tiles_the_frames(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    # SB3's logger makes a folder of its own in the system's temporary one
    # for every model; keep it in the test's.
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3-log"))
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from underwater_nav.sb3 import UnderwaterNavSB3VecEnv

    venv = VecMonitor(UnderwaterNavSB3VecEnv(4, disturbance="current_h", render_mode="rgb_array", seed=0))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    # VecMonitor saw episodes end (128 steps an environment, past the time limit).
    assert len(model.ep_info_buffer) > 0
    image = venv.render(mode="rgb_array")
    assert image.shape == (960, 960, 3) and image.dtype == np.uint8
    # A model saved on it loads onto the registered env of the same dtype
    # (SB3 compares the spaces, dtype included).
    from stable_baselines3.common.env_util import make_vec_env

    import underwater_nav

    path = tmp_path / "model"
    model.save(path)
    PPO.load(path, env=make_vec_env(underwater_nav.ENV_ID, n_envs=2, env_kwargs={"dtype": np.float32}))
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        PPO.load(path, env=make_vec_env(underwater_nav.ENV_ID, n_envs=2))
    # SB3's per-environment reset options are refused, naming the batch's own.
    inner = venv.venv
    inner.set_options({"start": (1.0, 2.0, 0.0, 0.0)})
    with pytest.raises(ValueError, match="options are not supported.*'starts'"):
        inner.reset()
    venv.close()
