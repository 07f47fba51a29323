"""The vector env against the single env, step for step, and against
Gymnasium's own SyncVectorEnv in the same autoreset mode."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import underwater_nav
from underwater_nav import UnderwaterNavEnv, UnderwaterNavVectorEnv

CASES = [
    ("swirl", False, {}),
    ("current_h", True, {}),
    ("constant", "estimate", {}),
    (["swirl", "current_v"], {"history": 2}, {}),
    (None, "estimate", {"randomized_disturbance": {}}),
    (None, False, {"randomized_disturbance": {}, "probes": 3}),
    # Short episodes, so that many end by truncation too.
    ("swirl", False, {"max_episode_steps": 7, "goal_radius": 3.0}),
]


def random_actions(rng: np.random.Generator, n: int, dtype) -> np.ndarray:
    # Beyond [−1, 1] on purpose: the simulator clips, and zeros head along +x.
    actions = rng.uniform(-2.0, 2.0, (n, 2)).astype(dtype)
    actions[rng.random(n) < 0.05] = 0.0
    return actions


def step_as_singles(vector, singles, rng: np.random.Generator, steps: int) -> tuple[int, int, int]:
    """Steps `vector` and `singles` (environment `i` beside `singles[i]`, each
    at the same point of the same episode) under the same random actions for
    `steps` steps, asserting that they agree bit for bit, final observations
    and automatic resets included. Returns the episodes ended, terminated
    and truncated."""
    n = vector.num_envs
    ended_count = terminated_count = truncated_count = 0
    for _ in range(steps):
        actions = random_actions(rng, n, np.float32)
        observations, rewards, terminated, truncated, infos = vector.step(actions)
        for i, env in enumerate(singles):
            single_obs, reward, term, trunc, _ = env.step(actions[i])
            assert rewards[i] == reward == -1.0
            assert (terminated[i], truncated[i]) == (term, trunc)
            if term or trunc:
                assert infos["_final_obs"][i] and infos["_final_info"][i]
                assert np.array_equal(infos["final_obs"][i], single_obs)
                single_obs, _ = env.reset()
            elif infos:
                assert not infos["_final_obs"][i]
            assert np.array_equal(observations[i], single_obs)
        ended = terminated | truncated
        assert not np.any(terminated & truncated)
        assert bool(infos) == bool(ended.any())
        if infos:
            assert np.array_equal(infos["_final_obs"], ended)
            assert np.array_equal(vector.episode_lengths() > 0, ended)
        ended_count += ended.sum()
        terminated_count += terminated.sum()
        truncated_count += truncated.sum()
    return ended_count, terminated_count, truncated_count


@pytest.mark.parametrize(("disturbance", "memory", "config"), CASES)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_vector_env_equals_single_envs_step_for_step(disturbance, memory, config, dtype):
    n, seed = 5, 2024
    vector = UnderwaterNavVectorEnv(n, disturbance, memory, config, dtype=dtype)
    singles = [UnderwaterNavEnv(disturbance, memory, config, dtype=dtype, stream=i) for i in range(n)]
    observations, _ = vector.reset(seed=seed)
    expected = np.stack([env.reset(seed=seed)[0] for env in singles])
    assert observations.dtype == dtype and np.array_equal(observations, expected)
    rng = np.random.default_rng(0)
    ended_count, terminated_count, truncated_count = step_as_singles(vector, singles, rng, 300)
    assert ended_count > 0
    if config.get("max_episode_steps"):
        assert terminated_count > 0 and truncated_count > 0


@pytest.mark.parametrize(("disturbance", "memory", "config"), CASES)
def test_vector_env_reset_to_starts_equals_single_envs_reset_to_a_start(disturbance, memory, config):
    # `reset(seed=s, options={"starts": S})` is `reset(seed=s)` then
    # environment i started from S[i]: the single env of stream i reset with
    # seed s, then reset to S[i]. Then the same steps and automatic resets
    # (under domain randomisation, the same fields); a later reset to starts
    # without a seed, mid-episode, continues each stream.
    n, seed = 4, 99
    rng = np.random.default_rng(3)
    vector = UnderwaterNavVectorEnv(n, disturbance, memory, config)
    singles = [UnderwaterNavEnv(disturbance, memory, config, stream=i) for i in range(n)]
    for reset_seed in (seed, None):
        starts = rng.uniform(-8.0, 8.0, (n, 4))
        observations, info = vector.reset(seed=reset_seed, options={"starts": starts})
        assert info == {}
        expected = []
        for i, env in enumerate(singles):
            if reset_seed is not None:
                env.reset(seed=reset_seed)
            expected.append(env.reset(options={"start": starts[i]})[0])
        assert np.array_equal(observations, np.stack(expected))
        assert np.array_equal(observations[:, :4], starts)
        assert np.array_equal(vector.unwrapped._batch.steps(), np.zeros(n))
        ended_count, _, _ = step_as_singles(vector, singles, rng, 150)
        assert ended_count > 0


def test_reset_to_starts_takes_lists_and_float32_observations():
    starts = [[6.0, -3.0, 0.0, 1.0], [5.0, 1.0, 0.0, 0.0]]
    vector = UnderwaterNavVectorEnv(2, "swirl", dtype=np.float32)
    observations, _ = vector.reset(options={"starts": starts})
    assert observations.dtype == np.float32
    assert np.array_equal(observations, np.array(starts, dtype=np.float32))


def test_bad_starts_are_refused_and_change_nothing():
    env = UnderwaterNavVectorEnv(3, "swirl")
    twin = UnderwaterNavVectorEnv(3, "swirl")
    observations, _ = env.reset(seed=0)
    twin.reset(seed=0)
    env.step(np.ones((3, 2)))
    twin.step(np.ones((3, 2)))
    observations = env.unwrapped._batch.observations()
    shape_error = re.escape(
        "options['starts'] must hold one start (x, y, v_x, v_y) per environment, "
        "shape (num_envs, 4) = (3, 4), got shape "
    )
    for starts, shape in [
        (np.zeros((2, 4)), "(2, 4)"),
        (np.zeros((3, 3)), "(3, 3)"),
        (np.zeros(4), "(4,)"),
        (np.zeros((1, 3, 4)), "(1, 3, 4)"),
        ([(0.0, 0.0, 0.0, 0.0)] * 4, "(4, 4)"),
    ]:
        with pytest.raises(ValueError, match=shape_error + re.escape(shape)):
            env.reset(seed=5, options={"starts": starts})
    starts = np.zeros((3, 4))
    starts[2, 1] = np.inf
    with pytest.raises(
        ValueError,
        match=re.escape(
            "BatchEnv::reset_env_to: start State { x: 0.0, y: inf, vx: 0.0, vy: 0.0 } of environment 2 is not finite"
        ),
    ):
        env.reset(seed=5, options={"starts": starts})
    starts[2, 1] = 0.0
    starts[0, 3] = np.nan
    with pytest.raises(ValueError, match=r"start State \{ x: 0.0, y: 0.0, vx: 0.0, vy: NaN \} of environment 0"):
        env.reset(options={"starts": starts})
    with pytest.raises(ValueError, match=r"unknown reset options \['start'\]: the only option is 'starts'"):
        env.reset(options={"start": (0.0, 0.0, 0.0, 0.0)})
    # The extension refuses a bad shape by itself too.
    with pytest.raises(
        ValueError,
        match=re.escape("BatchEnv::reset_to: starts have shape [3, 3], expected (n_envs, 4) = (3, 4)"),
    ):
        env.unwrapped._batch.reset_to(np.zeros((3, 3)))
    # Nothing changed: not the episodes, not the RNGs (no re-seeding).
    assert np.array_equal(env.unwrapped._batch.observations(), observations)
    assert np.array_equal(env.unwrapped._batch.steps(), [1, 1, 1])
    assert np.array_equal(env.reset()[0], twin.reset()[0])


def test_vector_env_matches_gymnasium_sync_vector_env_in_same_step_mode():
    n, seed = 4, 7
    kwargs = {"disturbance": "swirl", "memory": "estimate", "config": {"max_episode_steps": 30}}
    ours = UnderwaterNavVectorEnv(n, **kwargs)
    theirs = SyncVectorEnv(
        [lambda i=i: UnderwaterNavEnv(**kwargs, stream=i) for i in range(n)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert ours.observation_space == theirs.observation_space
    assert ours.action_space == theirs.action_space
    # Sync seeds environment i with seed + i; ours takes one seed, stream i.
    obs_ours, _ = ours.reset(seed=seed)
    obs_theirs, _ = theirs.reset(seed=[seed] * n)
    assert np.array_equal(obs_ours, obs_theirs)
    rng = np.random.default_rng(1)
    endings = 0
    for _ in range(200):
        actions = ours.action_space.sample() if rng.random() < 0.5 else random_actions(rng, n, np.float32)
        a = ours.step(actions)
        b = theirs.step(actions)
        for x, y in zip(a[:4], b[:4]):
            assert np.array_equal(x, y)
        info_ours, info_theirs = a[4], b[4]
        assert info_ours.keys() == info_theirs.keys()
        if info_theirs:
            mask = info_theirs["_final_obs"]
            endings += mask.sum()
            assert np.array_equal(info_ours["_final_obs"], mask)
            assert np.array_equal(info_ours["_final_info"], info_theirs["_final_info"])
            assert info_ours["final_info"] == info_theirs["final_info"] == {}
            assert np.array_equal(info_ours["final_obs"][mask], np.stack(info_theirs["final_obs"][mask]))
    assert endings > 0


NEXT_STEP_CASES = [
    ("swirl", "estimate", {"max_episode_steps": 30}),
    (None, "state_action", {"randomized_disturbance": {}, "probes": 2, "max_episode_steps": 12, "goal_radius": 3.0}),
    # A plan held over steps, and episodes of 2 steps (every other step a reset).
    (
        "swirl",
        {"history": 3},
        {"prior": "intercept_swirl_turning", "residual_scale": 0.25, "clip_residual": True, "replan_every": 4},
    ),
    ("current_h", False, {"max_episode_steps": 2}),
]


@pytest.mark.parametrize(("disturbance", "memory", "config"), NEXT_STEP_CASES)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_next_step_mode_matches_gymnasium_sync_vector_env(disturbance, memory, config, dtype):
    # AutoresetMode.NEXT_STEP: an ended episode's last observation is the
    # step's; the next step resets that environment (reward 0, its action
    # ignored). Step for step as SyncVectorEnv of the single envs in that mode.
    n, seed = 4, 3
    kwargs = {"disturbance": disturbance, "memory": memory, "config": config, "dtype": dtype}
    ours = UnderwaterNavVectorEnv(n, **kwargs, autoreset_mode=AutoresetMode.NEXT_STEP)
    theirs = SyncVectorEnv(
        [lambda i=i: UnderwaterNavEnv(**kwargs, stream=i) for i in range(n)],
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    assert ours.metadata["autoreset_mode"] == theirs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert ours.observation_space == theirs.observation_space
    obs_ours, _ = ours.reset(seed=seed)
    obs_theirs, _ = theirs.reset(seed=[seed] * n)
    assert np.array_equal(obs_ours, obs_theirs)
    rng = np.random.default_rng(2)
    resets = 0
    for _ in range(150):
        actions = random_actions(rng, n, np.float32)
        a = ours.step(actions)
        b = theirs.step(actions)
        for x, y in zip(a[:4], b[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert a[4] == b[4] == {}
        resets += int((a[1] == 0.0).sum())
        assert np.array_equal(ours.episode_lengths() > 0, a[2] | a[3])
    assert resets > n
    # Resets while resets wait (without a seed they drew once too often,
    # and every later episode of those environments was another's).
    for reset in ({}, {"options": {"starts": np.tile([4.0, -3.0, 0.0, 0.0], (n, 1))}}, {"seed": 9}):
        for _ in range(200):
            actions = random_actions(rng, n, np.float32)
            _, _, terminated, truncated, _ = ours.step(actions)
            theirs.step(actions)
            if (terminated | truncated).any():
                break
        assert ours._resetting is not None and ours._resetting.any()
        # SyncVectorEnv hands its options to every single env alike.
        theirs_reset = (
            {"seed": [reset["seed"]] * n}
            if "seed" in reset
            else {"options": {"start": (4.0, -3.0, 0.0, 0.0)}} if "options" in reset else {}
        )
        assert np.array_equal(ours.reset(**reset)[0], theirs.reset(**theirs_reset)[0])
        for _ in range(60):
            actions = random_actions(rng, n, np.float32)
            for x, y in zip(ours.step(actions)[:4], theirs.step(actions)[:4]):
                assert np.array_equal(x, y)
            # The steps of each episode, its last included, as there.
            assert ours.steps().tolist() == [env.steps for env in theirs.envs]


def test_next_step_mode_with_pushes_steps_as_single_envs_reset_on_the_next_step():
    # An adversary's pushes or disturbances, and rows of a resetting
    # environment that hold anything at all (ignored, as its action).
    n = 3
    kwargs = {"disturbance": "swirl", "memory": True, "config": {"max_episode_steps": 9, "goal_radius": 2.0}}
    ours = UnderwaterNavVectorEnv(n, **kwargs, autoreset_mode="NextStep")
    singles = [UnderwaterNavEnv(**kwargs, stream=i) for i in range(n)]
    ours.reset(seed=4)
    for env in singles:
        env.reset(seed=4)
    rng = np.random.default_rng(7)
    waiting = np.zeros(n, dtype=bool)
    resets = 0
    for t in range(120):
        actions = random_actions(rng, n, np.float64)
        pushes = rng.uniform(-0.4, 0.4, (n, 2))
        actions[waiting] = np.nan
        pushes[waiting] = np.inf
        keyword = "pushes" if t % 2 else "disturbances"
        observations, rewards, terminated, truncated, infos = ours.step(actions, **{keyword: pushes})
        assert infos == {}
        for i, env in enumerate(singles):
            if waiting[i]:
                expected = (env.reset()[0], 0.0, False, False)
                resets += 1
            else:
                single = {"pushes": "push", "disturbances": "disturbance"}[keyword]
                obs, reward, term, trunc, _ = env.step(actions[i], **{single: pushes[i]})
                expected = (obs, reward, term, trunc)
            assert np.array_equal(observations[i], expected[0]), (t, i)
            assert (rewards[i], terminated[i], truncated[i]) == expected[1:], (t, i)
        waiting = terminated | truncated
    assert resets > n


def test_next_step_mode_takes_gymnasiums_vector_observation_wrappers():
    # Refused in same-step mode; as on SyncVectorEnv in next-step mode.
    import gymnasium.wrappers.vector as vector_wrappers

    n = 3
    ours = gym.make_vec(underwater_nav.ENV_ID, num_envs=n, disturbance="swirl", autoreset_mode="NextStep")
    assert isinstance(ours.unwrapped, UnderwaterNavVectorEnv)
    theirs = SyncVectorEnv(
        [lambda i=i: UnderwaterNavEnv("swirl", stream=i) for i in range(n)], autoreset_mode=AutoresetMode.NEXT_STEP
    )
    wrap = lambda envs: vector_wrappers.RecordEpisodeStatistics(  # noqa: E731
        vector_wrappers.TransformObservation(
            vector_wrappers.NormalizeObservation(envs), lambda o: np.clip(o, -10.0, 10.0), envs.observation_space
        )
    )
    ours, theirs = wrap(ours), wrap(theirs)
    a, _ = ours.reset(seed=1)
    b, _ = theirs.reset(seed=[1] * n)
    assert np.array_equal(a, b)
    episodes = 0
    for _ in range(250):
        actions = np.tile([-1.0, 0.3], (n, 1)).astype(np.float32)
        a = ours.step(actions)
        b = theirs.step(actions)
        for x, y in zip(a[:4], b[:4]):
            assert np.array_equal(x, y)
        assert a[4].keys() == b[4].keys()
        if "episode" in b[4]:
            episodes += int(b[4]["_episode"].sum())
            for key in ("r", "l"):
                assert np.array_equal(a[4]["episode"][key], b[4]["episode"][key])
    assert episodes >= n


def test_autoreset_modes_other_than_same_and_next_step_are_refused():
    for mode in (AutoresetMode.DISABLED, "Disabled", "next_step", 1):
        with pytest.raises(ValueError, match=r"autoreset_mode must be AutoresetMode.SAME_STEP or AutoresetMode.NEXT_STEP"):
            UnderwaterNavVectorEnv(2, autoreset_mode=mode)
    assert UnderwaterNavVectorEnv(2).metadata["autoreset_mode"] == AutoresetMode.SAME_STEP


def test_make_vec_uses_the_batch_and_truncates_at_101_steps():
    envs = gym.make_vec(underwater_nav.ENV_ID, num_envs=3, disturbance="zero")
    assert isinstance(envs.unwrapped, UnderwaterNavVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    observations, _ = envs.reset(seed=0)
    for step in range(1, 102):
        # Away from the goal: no episode can arrive.
        observations, _, terminated, truncated, infos = envs.step(observations[:, :2].astype(np.float32))
        assert not terminated.any()
        assert truncated.all() == (step == 101)
    assert np.array_equal(envs.unwrapped.episode_lengths(), [101, 101, 101])
    assert np.array_equal(envs.unwrapped.episodes_finished(), [1, 1, 1])
    # Signed, so that minus a length is the episode's return.
    for counts in (envs.unwrapped.episode_lengths(), envs.unwrapped.steps(), envs.unwrapped.episodes_finished()):
        assert counts.dtype == np.int64
    assert np.array_equal(-envs.unwrapped.episode_lengths(), [-101, -101, -101])
    assert infos["final_obs"].shape == (3, 4)


def test_max_episode_steps_is_the_simulators_time_limit_in_make_vec_and_make():
    # gym.make_vec hands it to the vector env, which refused the keyword.
    envs = gym.make_vec(underwater_nav.ENV_ID, num_envs=2, disturbance="zero", max_episode_steps=5)
    assert envs.unwrapped.config.max_episode_steps == 5
    observations, _ = envs.reset(seed=0)
    for step in range(1, 6):
        observations, _, terminated, truncated, _ = envs.step(observations[:, :2].astype(np.float32))
        assert not terminated.any() and truncated.all() == (step == 5)
    # Its spec makes it again, limit included.
    assert gym.make_vec(envs.spec).unwrapped.config.max_episode_steps == 5
    # Longer than the default too, and for the single env built directly.
    assert UnderwaterNavVectorEnv(2, max_episode_steps=300).config.max_episode_steps == 300
    assert UnderwaterNavEnv(max_episode_steps=300).config.max_episode_steps == 300
    # Two limits that disagree, or one that is not a count, are refused.
    with pytest.raises(ValueError, match=r"max_episode_steps=5, but config has max_episode_steps = 7"):
        UnderwaterNavVectorEnv(2, config={"max_episode_steps": 7}, max_episode_steps=5)
    with pytest.raises(ValueError, match="the EnvConfig given has max_episode_steps = 101"):
        UnderwaterNavEnv(config=underwater_nav.make_config("swirl"), max_episode_steps=5)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="max_episode_steps must be a positive integer"):
            UnderwaterNavVectorEnv(2, max_episode_steps=bad)
    # gym.make keeps its `max_episode_steps` for its TimeLimit wrapper,
    # which can only shorten the simulator's episodes (the README says so).
    env = gym.make(underwater_nav.ENV_ID, disturbance="zero", max_episode_steps=50)
    observation, _ = env.reset(seed=0)
    for step in range(1, 51):
        observation, _, terminated, truncated, _ = env.step(observation[:2].astype(np.float32))
    assert truncated and not terminated and env.unwrapped.steps == 50


def test_actions_in_any_float_layout():
    env = UnderwaterNavVectorEnv(3, "swirl")
    env.reset(seed=1)
    base = np.random.default_rng(0).uniform(-1, 1, (3, 2))
    results = []
    for actions in (base, base.astype(np.float32).astype(np.float64), np.asfortranarray(base), base.tolist()):
        env.reset(seed=1)
        results.append(env.step(actions)[0])
    assert np.array_equal(results[0], results[2]) and np.array_equal(results[0], results[3])
    env.reset(seed=1)
    float32 = env.step(base.astype(np.float32))[0]
    assert np.array_equal(float32, results[1])


def test_bad_actions_are_refused_naming_the_environment():
    env = UnderwaterNavVectorEnv(3, "swirl")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions have shape \[2, 2\], expected \(n_envs, 2\) = \(3, 2\)"):
        env.step(np.zeros((2, 2)))
    actions = np.zeros((3, 2))
    actions[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"actions of environment 1 are not finite: \[NaN, 0\]"):
        env.step(actions)
    with pytest.raises(ValueError, match="one seed"):
        env.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="num_envs"):
        UnderwaterNavVectorEnv(0)


def test_two_threads_at_once_are_told_so_and_change_nothing():
    """A step runs without the GIL, so a second thread may call in meanwhile:
    it is refused by name, and the env is as if only the calls that ran had."""
    import threading

    n = 100_000
    actions = np.full((n, 2), 0.5)
    shared = UnderwaterNavVectorEnv(n, "swirl")
    shared.reset(seed=3)
    done = threading.Event()
    stepped = []

    def stepping() -> None:
        while not done.is_set():
            shared.step(actions)
            stepped.append(1)

    worker = threading.Thread(target=stepping)
    worker.start()
    refused = []
    try:
        for _ in range(1000):
            for call in (lambda: shared.step(actions), shared.steps):
                try:
                    call()
                    stepped.append(call is not shared.steps)
                except RuntimeError as err:
                    refused.append(str(err))
            if len(refused) >= 5:
                break
    finally:
        done.set()
        worker.join()
    assert refused, "no call ever met another thread's step"
    for message in refused:
        assert "the env is in use by another thread" in message, message
        assert message.startswith(("UnderwaterNavVectorEnv.step:", "UnderwaterNavVectorEnv.steps:"))
    # Every call that ran stepped once; the refused ones did nothing.
    alone = UnderwaterNavVectorEnv(n, "swirl")
    alone.reset(seed=3)
    for _ in range(sum(stepped)):
        alone.step(actions)
    np.testing.assert_array_equal(shared.steps(), alone.steps())
    np.testing.assert_array_equal(shared.episodes_finished(), alone.episodes_finished())
    np.testing.assert_array_equal(shared.step(actions)[0], alone.step(actions)[0])


def test_gymnasiums_vector_wrappers_take_the_env_as_the_readme_says():
    import gymnasium.wrappers.vector as vector_wrappers

    envs = gym.make_vec(underwater_nav.ENV_ID, num_envs=3, disturbance="swirl")
    for wrapper in (vector_wrappers.RecordEpisodeStatistics, vector_wrappers.ClipAction, vector_wrappers.NormalizeReward):
        wrapped = wrapper(envs)
        wrapped.reset(seed=0)
        wrapped.step(np.zeros((3, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="autoreset_mode"):
        vector_wrappers.NormalizeObservation(envs)
    # The episode statistics count every step of every episode, the first
    # of an autoreset one too (Gymnasium before 1.4 took every vector env
    # for next-step autoreset, and counted the later episodes one short).
    recorded = vector_wrappers.RecordEpisodeStatistics(envs)
    recorded.reset(seed=0)
    counted, lengths, seen = np.zeros(3, dtype=int), [], []
    for _ in range(420):
        _, _, terminated, truncated, infos = recorded.step(np.tile([-1.0, 0.0], (3, 1)).astype(np.float32))
        counted += 1
        done = terminated | truncated
        lengths += list(counted[done])
        counted[done] = 0
        if "episode" in infos:
            seen += list(infos["episode"]["l"][infos["_episode"]])
    assert len(lengths) >= 9 and seen == lengths
    # The single env wrapped, then vectorised.
    synced = gym.make_vec(
        underwater_nav.ENV_ID,
        num_envs=3,
        vectorization_mode="sync",
        wrappers=[gym.wrappers.NormalizeObservation],
        disturbance="swirl",
    )
    observations, _ = synced.reset(seed=0)
    assert observations.shape == (3, 4)
    # And a randomising config names no one field.
    config = underwater_nav.make_config(config={"randomized_disturbance": {}})
    assert config.label == "randomized"
    with pytest.raises(ValueError, match="randomises the field"):
        config.disturbance_at(0.0, 0.0)


def test_a_thread_writing_the_actions_during_a_step_changes_nothing():
    """The actions are copied before the step, which runs without the GIL:
    a second thread writing NaN into them meanwhile is either seen by the
    check (a ValueError naming the environment) or not at all, never a
    panic or a non-finite state."""
    import threading

    n = 200_000
    env = UnderwaterNavVectorEnv(n, "swirl")
    env.reset(seed=0)
    actions = np.zeros((n, 2))
    stop = threading.Event()

    def writer() -> None:
        while not stop.is_set():
            actions[-1, 1] = np.nan
            actions[-1, 1] = 0.0

    thread = threading.Thread(target=writer)
    thread.start()
    outcomes = {"refused": 0, "stepped": 0}
    try:
        for _ in range(30):
            try:
                observations, *_ = env.step(actions)
            except ValueError as err:
                assert "actions of environment 199999 are not finite" in str(err)
                outcomes["refused"] += 1
                continue
            assert np.isfinite(observations).all()
            outcomes["stepped"] += 1
    finally:
        stop.set()
        thread.join()
    assert outcomes["stepped"] > 0, outcomes



def test_close_releases_the_simulator_and_a_later_use_says_so():
    import sys

    from underwater_nav import AttackerEnv, UnderwaterNavEnv, baseline_action

    envs = underwater_nav.UnderwaterNavVectorEnv(4, "swirl")
    envs.reset(seed=0)
    batch = envs._batch
    held = sys.getrefcount(batch)
    envs.close()
    # The env no longer holds the Rust batch (its memory goes with the
    # last reference), while the env object lives.
    assert sys.getrefcount(batch) == held - 1
    del batch
    for call in (lambda: envs.step(np.zeros((4, 2))), lambda: envs.reset(seed=1), envs.steps):
        with pytest.raises(RuntimeError, match="UnderwaterNavVectorEnv is closed"):
            call()
    envs.close()
    for env, action in ((UnderwaterNavEnv("swirl"), (0.0, 0.0)), (AttackerEnv(baseline_action, "swirl"), (0.0,))):
        env.reset(seed=0)
        env.close()
        with pytest.raises(RuntimeError, match="UnderwaterNavEnv is closed"):
            env.step(action)
        env.close()
    # Through gym.make's wrappers, as Gymnasium closes an environment.
    made = gym.make(underwater_nav.ENV_ID)
    made.reset(seed=0)
    made.close()
    with pytest.raises(RuntimeError, match="is closed"):
        made.reset(seed=0)


def test_a_reset_refused_for_another_threads_step_changes_no_seed():
    import threading

    envs = underwater_nav.UnderwaterNavVectorEnv(200_000, "swirl", memory={"history": 8})
    envs.reset(seed=1)
    actions = np.zeros((200_000, 2))
    done = threading.Event()

    def stepper():
        while not done.is_set():
            try:
                envs.step(actions)
            except RuntimeError:
                pass  # refused for the main thread's reset

    stepping = threading.Thread(target=stepper)
    stepping.start()
    refused, current = 0, envs.np_random_seed
    try:
        for attempt in range(1000):
            try:
                envs.reset(seed=1000 + attempt)
                current = envs.np_random_seed
            except RuntimeError as err:
                assert "in use by another thread" in str(err)
                # Refused, it changed nothing: not the seed either.
                assert envs.np_random_seed == current
                refused += 1
                if refused == 3:
                    break
    finally:
        done.set()
        stepping.join()
    assert refused == 3
