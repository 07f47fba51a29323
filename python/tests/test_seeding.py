"""Seeds reproduce, and name the Rust streams they claim to."""

from __future__ import annotations

import numpy as np
import pytest

from underwater_nav import UnderwaterNavEnv, UnderwaterNavVectorEnv


def rollout(env: UnderwaterNavEnv, seed: int | None, n_steps: int, action_seed: int = 0) -> list[np.ndarray]:
    """Observations of `n_steps` steps under random actions, resetting at each
    episode's end (seeded only the first time)."""
    rng = np.random.default_rng(action_seed)
    observation, _ = env.reset(seed=seed)
    seen = [observation]
    for _ in range(n_steps):
        observation, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 2))
        seen.append(observation)
        if terminated or truncated:
            observation, _ = env.reset()
            seen.append(observation)
    return seen


@pytest.mark.parametrize("memory", [False, True, "estimate", {"history": 2}])
def test_same_seed_same_episodes(memory):
    a = rollout(UnderwaterNavEnv("swirl", memory), 7, 400)
    b = rollout(UnderwaterNavEnv("swirl", memory), 7, 400)
    assert len(a) == len(b) > 400
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_different_seeds_different_starts():
    starts = {tuple(UnderwaterNavEnv().reset(seed=s)[0]) for s in range(20)}
    assert len(starts) == 20


def test_reseeding_replays_and_unseeded_envs_differ():
    env = UnderwaterNavEnv("current_v")
    first = rollout(env, 11, 300)
    again = rollout(env, 11, 300)
    assert all(np.array_equal(x, y) for x, y in zip(first, again))
    # Never seeded: each environment draws its own seed from the OS.
    unseeded = [UnderwaterNavEnv().reset()[0] for _ in range(2)]
    assert not np.array_equal(*unseeded)


def test_starts_are_uniform_in_the_rust_start_box():
    env = UnderwaterNavEnv(config={"start_position_bound": 3.0, "start_velocity_bound": 0.5})
    env.reset(seed=0)
    starts = np.array([env.reset()[0] for _ in range(2000)])
    assert np.all(np.abs(starts[:, :2]) <= 3.0) and np.all(np.abs(starts[:, 2:]) <= 0.5)
    assert np.abs(starts[:, :2]).max() > 2.9 and np.abs(starts[:, 2:]).max() > 0.49


def test_seeded_reset_to_a_start_reseeds_for_the_next_episodes():
    env = UnderwaterNavEnv("swirl")
    observation, _ = env.reset(seed=5, options={"start": (1.0, 2.0, 0.0, 0.0)})
    assert observation.tolist() == [1.0, 2.0, 0.0, 0.0]
    # The next start is the first draw of seed 5.
    assert np.array_equal(env.reset()[0], UnderwaterNavEnv("swirl").reset(seed=5)[0])


def test_stream_i_is_environment_i_of_a_batch():
    vector = UnderwaterNavVectorEnv(6, "swirl")
    batch_starts, _ = vector.reset(seed=99)
    for i in range(6):
        single, _ = UnderwaterNavEnv("swirl", stream=i).reset(seed=99)
        assert np.array_equal(single, batch_starts[i])
    # ... whatever the size of the batch.
    assert np.array_equal(UnderwaterNavVectorEnv(2, "swirl").reset(seed=99)[0], batch_starts[:2])


def test_domain_randomisation_draws_per_episode_and_reproduces():
    config = {"randomized_disturbance": {}}
    fields = []
    for _ in range(2):
        env = UnderwaterNavEnv(memory="estimate", config=config)
        env.reset(seed=3)
        fields.append([env.disturbance_at(0.0, 0.0)] + [env.reset() and env.disturbance_at(0.0, 0.0) for _ in range(5)])
    assert fields[0] == fields[1]
    assert len(set(fields[0])) > 1
