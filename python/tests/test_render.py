"""``render_mode="rgb_array"``: frames of the field, the goal, the path and
the vehicle (``underwater_nav/render.py``), which change nothing of the
episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import RenderCollection
from test_env_checker import run_checker

import underwater_nav
from underwater_nav import AttackerEnv, UnderwaterNavEnv, baseline_action
from underwater_nav.render import FRAME_SIZE, _FIELD, _GOAL, _PATH, _VEHICLE, view_half_width


def pixel(world_x: float, world_y: float, env: UnderwaterNavEnv) -> tuple[int, int]:
    """The (row, column) of a world position in the env's frames."""
    half = view_half_width(env.config)
    scale = (FRAME_SIZE - 1) / (2 * half)
    return int(round((half - world_y) * scale)), int(round((world_x + half) * scale))


def has_colour(frame: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(frame == np.array(colour, dtype=np.uint8), axis=-1)


def run_baseline(env: gym.Env, seed: int, render_every_step: bool) -> tuple[list[np.ndarray], np.ndarray | None]:
    observation, _ = env.reset(seed=seed)
    observations, frame = [observation], None
    done = False
    while not done:
        observation, _, terminated, truncated, _ = env.step(baseline_action(observation))
        observations.append(observation)
        done = terminated or truncated
        if render_every_step:
            frame = env.render()
    if not render_every_step and env.render_mode is not None:
        frame = env.render()
    return observations, frame


def test_a_frame_shows_the_goal_the_vehicle_its_path_and_the_field():
    env = UnderwaterNavEnv("swirl", render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"] and env.metadata["render_fps"] == 10
    env.reset(seed=4)
    start = env.state
    first = env.render()
    assert first.shape == (FRAME_SIZE, FRAME_SIZE, 3) and first.dtype == np.uint8
    assert has_colour(first, _GOAL)[pixel(0.0, 0.0, env)]
    row, column = pixel(start[0], start[1], env)
    assert has_colour(first, _VEHICLE)[row, column]
    assert has_colour(first, _FIELD).sum() > 1000  # the swirl's arrows
    assert not has_colour(first, _PATH).any()  # no step yet
    for _ in range(20):
        env.step(baseline_action(env.state))
    later = env.render()
    row, column = pixel(env.state[0], env.state[1], env)
    assert has_colour(later, _VEHICLE)[row, column]
    assert has_colour(later, _PATH).sum() > 20
    # The start is on the path now, under the vehicle no more.
    row, column = pixel(start[0], start[1], env)
    assert not has_colour(later, _VEHICLE)[row, column]
    # A new episode starts a new path.
    env.reset(seed=5)
    assert not has_colour(env.render(), _PATH).any()
    # Still water: no arrows.
    still = UnderwaterNavEnv("zero", render_mode="rgb_array")
    still.reset(seed=4)
    assert not has_colour(still.render(), _FIELD).any()


def test_rendering_changes_nothing_of_the_episode_and_every_frame_is_the_same_however_often_asked():
    plain = UnderwaterNavEnv("swirl")
    every = UnderwaterNavEnv("swirl", render_mode="rgb_array")
    once = UnderwaterNavEnv("swirl", render_mode="rgb_array")
    for seed in (0, 7):
        observations, _ = run_baseline(plain, seed, False)
        with_every, frame_every = run_baseline(every, seed, True)
        with_once, frame_once = run_baseline(once, seed, False)
        for a, b, c in zip(observations, with_every, with_once, strict=True):
            assert a.tobytes() == b.tobytes() == c.tobytes()
        # The path drawn segment by segment as frames are asked for is the
        # path drawn at once.
        assert np.array_equal(frame_every, frame_once)


def test_without_a_render_mode_render_warns_and_returns_none():
    env = UnderwaterNavEnv("swirl")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode='rgb_array'"):
        assert env.render() is None


def test_gymnasiums_checker_and_render_wrappers_take_the_frames():
    # Through make, so that the checker also tries the other modes (None).
    run_checker(
        gym.make(underwater_nav.ENV_ID, disturbance="swirl", memory="estimate", render_mode="rgb_array").unwrapped,
        skip_render_check=False,
    )
    env = RenderCollection(gym.make(underwater_nav.ENV_ID, disturbance="current_h", render_mode="rgb_array"))
    observation, _ = env.reset(seed=2)
    for _ in range(5):
        observation, *_ = env.step(baseline_action(observation))
    frames = env.render()
    assert len(frames) == 6 and all(f.shape == (FRAME_SIZE, FRAME_SIZE, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[-1])


def test_the_attacker_renders_its_vehicle_under_attack():
    env = AttackerEnv(baseline_action, "zero", render_mode="rgb_array")
    assert env.render_mode == "rgb_array"
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.array([0.0], dtype=np.float32))
    frame = env.render()
    row, column = pixel(env.vehicle.state[0], env.vehicle.state[1], env.vehicle)
    assert has_colour(frame, _VEHICLE)[row, column]
    assert has_colour(frame, _PATH).sum() > 10
    assert np.array_equal(frame, env.vehicle.render())


def test_every_valid_start_square_makes_a_view():
    # Starts all at the goal (a bound of 0) divided by zero.
    for config in (
        {"start_position_bound": 0.0},
        {"start_position_bound": 0.0, "goal_radius": 1e-6},
        {"start_position_bound": 1000.0},
    ):
        env = UnderwaterNavEnv("swirl", config=config, render_mode="rgb_array")
        env.reset(seed=0)
        env.step(np.array([1.0, 0.0]))
        frame = env.render()
        assert frame.shape == (FRAME_SIZE, FRAME_SIZE, 3), config
        assert has_colour(frame, _VEHICLE).any() or has_colour(frame, _GOAL).any(), config


def test_a_path_far_outside_the_view_or_not_finite_is_drawn_to_the_edge_or_left_out():
    from underwater_nav.render import Frames

    frames = Frames(12.0, 1.0, size=64)
    frames.start(lambda x, y: (0.0, 0.0), 0.0, 5.0)
    for point in [(30.0, 5.0), (1e300, 1e300), (float("nan"), 0.0), (0.0, -5.0)]:
        frames.moved(*point)
        frame = frames.frame()
        assert frame.shape == (64, 64, 3)
    # The first segment runs to the right edge.
    assert has_colour(frame, _PATH)[:, -1].any()


@pytest.mark.parametrize("mode", ["SameStep", "NextStep"])
def test_the_vector_env_renders_each_environment_as_gymnasiums_sync_vector_env_does(mode):
    # Domain randomisation (a field an episode) and short episodes: frames
    # after autoresets of either mode, each under its own environment's field.
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from underwater_nav import UnderwaterNavVectorEnv

    n, seed = 3, 11
    kwargs = {
        "disturbance": None,
        "memory": "estimate",
        "config": {"randomized_disturbance": {}, "max_episode_steps": 20, "goal_radius": 2.0},
    }
    ours = UnderwaterNavVectorEnv(n, **kwargs, render_mode="rgb_array", autoreset_mode=mode)
    theirs = SyncVectorEnv(
        [lambda i=i: UnderwaterNavEnv(**kwargs, stream=i, render_mode="rgb_array") for i in range(n)],
        autoreset_mode=AutoresetMode(mode),
    )
    assert ours.render_mode == theirs.render_mode == "rgb_array"
    assert ours.metadata["render_modes"] == ["rgb_array"] and ours.metadata["render_fps"] == 10
    ours.reset(seed=seed)
    theirs.reset(seed=[seed] * n)
    rng = np.random.default_rng(5)
    endings = compared = 0
    for step in range(70):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        _, _, terminated, truncated, _ = ours.step(actions)
        theirs.step(actions)
        endings += int((terminated | truncated).sum())
        # Not every step: a frame asked for after several steps draws them all.
        if rng.random() < 0.4 or step == 69:
            frames = ours.render()
            assert isinstance(frames, tuple) and len(frames) == n
            for mine, its in zip(frames, theirs.render()):
                assert mine.shape == (FRAME_SIZE, FRAME_SIZE, 3) and mine.dtype == np.uint8
                assert np.array_equal(mine, its)
            compared += 1
    assert endings > n and compared > 10
    # 600 steps unrendered: the steps are handed to the frames every 256,
    # several episodes ending meanwhile.
    for _ in range(600):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        ours.step(actions)
        theirs.step(actions)
    for mine, its in zip(ours.render(), theirs.render()):
        assert np.array_equal(mine, its)
    # An episode drawn first at the step that ends it (next-step autoreset
    # shows its last position then), under its own field: the batch holds
    # the next episode's by then.
    ends = np.zeros(n, dtype=int)
    for _ in range(200):
        actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        _, _, terminated, truncated, _ = ours.step(actions)
        theirs.step(actions)
        ends += terminated | truncated
        # A second end since the last frame: an episode wholly unrendered.
        if (ends >= 2).any():
            for mine, its in zip(ours.render(), theirs.render()):
                assert np.array_equal(mine, its)
            break
    else:
        raise AssertionError("no episode ended twice")
    # Three environments, three pictures.
    frames = ours.render()
    assert not np.array_equal(frames[0], frames[1]) and not np.array_equal(frames[1], frames[2])
    # A reset to given starts starts every picture again there.
    starts = np.array([[3.0, 4.0, 0.0, 0.0], [-5.0, 1.0, 0.0, 0.0], [0.0, -6.0, 0.0, 0.0]])
    ours.reset(options={"starts": starts})
    for frame, (x, y, _, _) in zip(ours.render(), starts):
        assert not has_colour(frame, _PATH).any()
        row, column = pixel(x, y, UnderwaterNavEnv(**kwargs))
        assert has_colour(frame, _VEHICLE)[row, column]


def test_the_vector_env_made_by_make_vec_renders_and_without_a_mode_warns():
    from underwater_nav import UnderwaterNavVectorEnv

    envs = gym.make_vec(underwater_nav.ENV_ID, num_envs=2, disturbance="swirl", render_mode="rgb_array")
    assert isinstance(envs.unwrapped, UnderwaterNavVectorEnv) and envs.render_mode == "rgb_array"
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2), dtype=np.float32))
    frames = envs.render()
    assert len(frames) == 2 and all(has_colour(f, _VEHICLE).any() for f in frames)
    plain = UnderwaterNavVectorEnv(2, "swirl")
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode='rgb_array'"):
        assert plain.render() is None


def test_a_render_from_another_thread_during_a_step_is_refused_and_changes_nothing():
    # A render is Python through and through: it was not refused, and raced
    # the step's recording (frames wrong, or a step failing after it moved).
    import sys
    import threading

    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from underwater_nav import UnderwaterNavVectorEnv

    n = 2
    kwargs = {"disturbance": "constant", "config": {"max_episode_steps": 15}}
    ours = UnderwaterNavVectorEnv(n, **kwargs, render_mode="rgb_array")
    theirs = SyncVectorEnv(
        [lambda i=i: UnderwaterNavEnv(**kwargs, stream=i, render_mode="rgb_array") for i in range(n)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    ours.reset(seed=4)
    theirs.reset(seed=[4] * n)
    rng = np.random.default_rng(8)
    taken: list[np.ndarray] = []
    refused = {"step": 0, "render": 0}
    done = threading.Event()

    def stepping() -> None:
        for _ in range(3000):
            actions = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
            try:
                ours.step(actions)
            except RuntimeError as err:
                assert "in use by another thread" in str(err)
                refused["step"] += 1
                continue
            taken.append(actions)
        done.set()

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        thread = threading.Thread(target=stepping)
        thread.start()
        while not done.is_set():
            try:
                ours.render()
            except RuntimeError as err:
                assert "in use by another thread" in str(err)
                refused["render"] += 1
        thread.join()
    finally:
        sys.setswitchinterval(interval)
    assert sum(refused.values()) > 0, refused
    for actions in taken:
        theirs.step(actions)
    for mine, its in zip(ours.render(), theirs.render()):
        assert np.array_equal(mine, its)


@pytest.mark.parametrize("rendered_first", [False, True])
def test_a_closed_env_releases_its_simulator_and_refuses_to_render(rendered_first):
    # A field not yet drawn held the simulator past close(), and a render
    # after it worked or not by what had been drawn.
    import sys

    from underwater_nav import UnderwaterNavVectorEnv

    for env, inner in (
        (UnderwaterNavVectorEnv(3, "swirl", render_mode="rgb_array"), "_batch"),
        (UnderwaterNavEnv("swirl", render_mode="rgb_array"), "_env"),
    ):
        env.reset(seed=1)
        if rendered_first:
            env.render()
        env.reset(seed=2)
        simulator = getattr(env, inner)
        before = sys.getrefcount(simulator)
        env.close()
        # Only `simulator` and the call's argument are left.
        assert sys.getrefcount(simulator) == 2 < before, type(env).__name__
        with pytest.raises(RuntimeError, match="is closed"):
            env.render()


def test_the_vector_envs_field_of_one_environment_is_read_by_its_index():
    from underwater_nav import UnderwaterNavVectorEnv

    envs = UnderwaterNavVectorEnv(3, config={"randomized_disturbance": {}})
    observations, _ = envs.reset(seed=0)
    batch = envs._batch
    # Domain randomisation: a field an environment.
    fields = [batch.disturbance_at(i, 1.0, 2.0) for i in range(3)]
    assert len(set(fields)) == 3
    assert np.array_equal(batch.states(), observations[:, :4])
    for bad, error in ((3, IndexError), (10**30, ValueError), (-1, ValueError), (1.0, TypeError), (True, TypeError)):
        with pytest.raises(error, match="BatchEnv.disturbance_at"):
            batch.disturbance_at(bad, 0.0, 0.0)
