"""The baseline row of the paper's Table 1, from Python, on the authors'
100 test starts: the numbers `crates/experiments/tests/baseline.rs` pins
for the Rust evaluation, to every digit shown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from underwater_nav import UnderwaterNavEnv, UnderwaterNavVectorEnv, baseline_action

PAPER_GAMMA = 0.9999

# crates/experiments/tests/baseline.rs (and shared/paper/REFERENCE.md):
# discounted return, mean ± population std; undiscounted mean; episodes
# shorter than 101 steps; arrivals on the 101st step.
RUST_BASELINE = {
    "swirl": ("-79.117 ± 25.15", "-79.5", 63, 1),
    "current_v": ("-68.897 ± 23.61", "-69.2", 83, 0),
    "current_h": ("-69.043 ± 24.92", "-69.3", 80, 3),
    "constant": ("-59.072 ± 17.58", "-59.3", 100, 0),
}


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and population std, summed in order as `experiments::MeanStd`."""
    n = len(values)
    mean = sum(values) / n
    variance = sum((v - mean) * (v - mean) for v in values) / n
    return mean, math.sqrt(variance)


def run_baseline(env: UnderwaterNavEnv, start) -> tuple[int, bool, float, float]:
    """One episode of the baseline from `start`: length, reached, undiscounted
    and discounted return (γ^(t−1) by `**`, as the Rust `powf` and the
    authors' `gamma ** (t − 1)`)."""
    observation, _ = env.reset(options={"start": start})
    length, undiscounted, discounted = 0, 0.0, 0.0
    while True:
        observation, reward, terminated, truncated, _ = env.step(baseline_action(observation))
        length += 1
        undiscounted += reward
        discounted += PAPER_GAMMA ** (length - 1) * reward
        assert not (terminated and truncated)
        if terminated or truncated:
            return length, terminated, undiscounted, discounted


def run_baseline_batch(envs: UnderwaterNavVectorEnv, starts) -> list[tuple[int, bool, float, float]]:
    """The first episode of every environment of `envs`, started from
    `starts` (one per environment) and run by the baseline in lockstep: what
    `run_baseline` gives for each start, summed in the same order."""
    observations, _ = envs.reset(seed=0, options={"starts": np.array(starts)})
    assert np.array_equal(observations, np.array(starts))
    n = envs.num_envs
    episodes: list[tuple[int, bool, float, float] | None] = [None] * n
    undiscounted, discounted = [0.0] * n, [0.0] * n
    for length in range(1, envs.config.max_episode_steps + 1):
        actions = np.array([baseline_action(observation) for observation in observations])
        observations, rewards, terminated, truncated, infos = envs.step(actions)
        assert not np.any(terminated & truncated)
        for i in range(n):
            if episodes[i] is not None:
                continue  # the environment is in a later episode, from its RNG
            reward = float(rewards[i])
            undiscounted[i] += reward
            discounted[i] += PAPER_GAMMA ** (length - 1) * reward
            if terminated[i] or truncated[i]:
                assert infos["_final_obs"][i] and envs.episode_lengths()[i] == length
                episodes[i] = (length, bool(terminated[i]), undiscounted[i], discounted[i])
    # Every episode ends by the time limit.
    assert all(episode is not None for episode in episodes)
    return episodes


@pytest.mark.parametrize("disturbance", list(RUST_BASELINE))
def test_baseline_reproduces_table_1(disturbance, paper_starts):
    env = UnderwaterNavEnv(disturbance=disturbance)
    episodes = [run_baseline(env, start) for start in paper_starts]
    mean, std = mean_std([e[3] for e in episodes])
    row, undiscounted_mean, shorter_than_101, last_step_arrivals = RUST_BASELINE[disturbance]
    assert f"{mean:.3f} ± {std:.2f}" == row
    assert f"{mean_std([e[2] for e in episodes])[0]:.1f}" == undiscounted_mean
    assert sum(1 for e in episodes if e[0] < 101) == shorter_than_101
    assert all(e[1] for e in episodes if e[0] < 101)
    assert sum(1 for e in episodes if e[1] and e[0] == 101) == last_step_arrivals
    # The return is minus the length: reward −1 on every step.
    assert all(e[2] == -e[0] for e in episodes)


@pytest.mark.parametrize("disturbance", list(RUST_BASELINE))
def test_the_vector_env_from_the_paper_starts_scores_each_episode_as_the_single_env(disturbance, paper_starts):
    # All 100 test starts at once, through `reset(options={"starts": ...})`:
    # every episode's length, arrival and returns equal the single env's,
    # bit for bit, and so does the row of Table 1.
    single = UnderwaterNavEnv(disturbance=disturbance)
    expected = [run_baseline(single, start) for start in paper_starts]
    envs = UnderwaterNavVectorEnv(len(paper_starts), disturbance=disturbance)
    episodes = run_baseline_batch(envs, paper_starts)
    assert episodes == expected
    mean, std = mean_std([e[3] for e in episodes])
    assert f"{mean:.3f} ± {std:.2f}" == RUST_BASELINE[disturbance][0]


def test_the_swirl_row_is_not_the_zero_fields(paper_starts):
    # The check above can fail: without the field the same policy scores otherwise.
    env = UnderwaterNavEnv(disturbance="zero")
    mean, _ = mean_std([run_baseline(env, s)[3] for s in paper_starts])
    assert f"{mean:.3f}" != "-79.117"


def test_the_batch_baseline_is_the_single_one_row_by_row_and_the_unit_vector_to_the_goal():
    from underwater_nav import baseline_actions

    rng = np.random.default_rng(3)
    observations = rng.uniform(-30.0, 30.0, size=(257, 8))
    actions = baseline_actions(observations)
    assert actions.shape == (257, 2) and actions.dtype == np.float64
    for row, action in zip(observations, actions):
        assert tuple(action) == baseline_action(row)
    r = np.hypot(observations[:, 0], observations[:, 1])
    np.testing.assert_allclose(actions, -observations[:, :2] / r[:, None], rtol=0, atol=1e-15)
    # float32 observations are widened, not refused.
    assert baseline_actions(observations.astype(np.float32)).shape == (257, 2)


def test_the_batch_baseline_refuses_observations_without_a_position():
    from underwater_nav import baseline_actions

    with pytest.raises(ValueError, match="baseline_actions"):
        baseline_actions(np.zeros((3, 1)))
