"""Trained agents from Python: two agents of the quick profile and one of
the authors' (tests/fixtures/, see its README) replay their committed
evaluations episode for episode, with mean and with sampled actions, over
the held-out suite and under the analytic attacker; bad files and bad
observations are refused with the file or the shape named."""

from __future__ import annotations

import json
import math
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

import underwater_nav
from conftest import REPO
from underwater_nav import Agent, AgentError
from underwater_nav.suite import Suite, committed_lengths, first_episodes, running_actions

FIXTURES = REPO / "python" / "tests" / "fixtures"
JOBS = REPO / "results" / "quick" / "jobs"
HELDOUT = REPO / "configs" / "heldout.toml"

PPO = "ppo-swirl-seed0"
"""PPO trained on the swirl: the network alone, 4 observed values."""

AUTHORS = "authors_robust_memory-seed0"
"""The authors' released robust agent with memory, imported: observes the
paper's [s_n, s_{n-1}]."""

PROMOTED = "rarl_angle_swirl_turning_clipped_blind_sixteenth-seed0"
"""The promoted robust method: a sixteenth-weight correction of the turning
swirl controller, which reads three steps of history the policy does not
observe."""


def agent(name: str) -> Agent:
    return Agent.load(FIXTURES / f"{name}.json")


def job(name: str) -> dict:
    return json.loads((JOBS / f"{name}.json").read_text())


def episodes_from(policy, envs, starts: np.ndarray) -> tuple[list, list]:
    """Episode lengths and arrivals from `starts`, the policy acting on the
    running episodes alone, as the Rust evaluation does."""
    outcomes = first_episodes(
        envs, starts, lambda observations, running: envs.step(running_actions(policy, observations, running))
    )
    return outcomes.lengths.tolist(), outcomes.reached.tolist()


@pytest.mark.parametrize("name", [PPO, AUTHORS, PROMOTED])
def test_a_trained_agent_replays_its_committed_test_episodes(name, paper_starts):
    loaded = agent(name)
    starts = np.asarray(paper_starts)
    evaluations = job(name)["evaluations"]
    assert evaluations, name
    for evaluation in evaluations:
        field = evaluation["disturbance"]
        mean = episodes_from(loaded, loaded.make_vec(len(starts), field), starts)
        assert mean == (evaluation["test_deterministic"]["lengths"], evaluation["test_deterministic"]["reached"]), field
        sampled = episodes_from(loaded.sampler(), loaded.make_vec(len(starts), field), starts)
        assert sampled == (evaluation["test_stochastic"]["lengths"], evaluation["test_stochastic"]["reached"]), field
        # Sampling changes the episodes: the test above could fail.
        assert sampled != mean, field


@pytest.mark.parametrize("name", [PPO, AUTHORS, PROMOTED])
def test_a_trained_agent_replays_its_committed_heldout_measurement(name):
    suite = Suite.load(HELDOUT)
    for actions, sampled in (("deterministic", False), ("stochastic", True)):
        mine = suite.evaluate(agent(name), sampled=sampled)
        committed = committed_lengths(JOBS / f"{name}.json", actions)
        assert list(mine) == list(committed) and len(mine) == 40
        for field, outcome in mine.items():
            assert np.array_equal(outcome.lengths, committed[field].lengths), (actions, field)
            assert np.array_equal(outcome.reached, committed[field].reached), (actions, field)
    with pytest.raises(ValueError, match="sampled=True needs an Agent"):
        suite.evaluate(underwater_nav.baseline_actions, sampled=True)


def test_the_promoted_agent_in_still_water_replays_the_attacks_unpushed_row(paper_starts):
    # The Rust attack's "none" row scores the agent in its own environment
    # in still water with mean actions; the analytic attack (replayed in
    # test_attack.py) costs it steps.
    # As the Rust attack acts: one call a step on the episodes still
    # running (a loop of one observation at a time may end an episode a
    # step apart: a one-row product rounds otherwise).
    loaded = agent(PROMOTED)
    record = job(PROMOTED)["robustness"]["attack"]
    lengths, reached = episodes_from(loaded, loaded.make_vec(len(paper_starts), "zero"), np.array(paper_starts))
    assert lengths == record["none"]["lengths"] and reached == record["none"]["reached"]
    assert sum(record["analytic"]["lengths"]) > sum(lengths)


def test_an_agent_acts_in_its_own_environment_under_any_field():
    loaded = agent(PROMOTED)
    assert (loaded.obs_dim, loaded.act_dim) == (4, 2)
    own = loaded.env_config
    assert (own.label, own.memory, own.obs_dim) == ("zero", "history3", 4)
    under = loaded.config("current_h")
    assert (under.label, under.memory, under.obs_dim) == ("current_h", "history3", 4)
    assert under.disturbance_at(0.0, 3.0) != own.disturbance_at(0.0, 3.0)
    assert "prior = \"intercept_swirl_turning\"" in under.to_toml()
    assert "residual_scale = 0.0625" in under.to_toml()
    env = loaded.make_env({"kind": "swirl", "b": 0.3, "x0": -2.0, "y0": 4.0})
    observation, _ = env.reset(seed=3)
    assert env.observation_space.shape == (4,) and env.observation_space.contains(observation)
    authors = agent(AUTHORS)
    assert (authors.obs_dim, authors.env_config.memory, authors.env_config.label) == (8, "state", "zero")
    ppo = agent(PPO)
    assert ppo.env_config.label == "swirl" and ppo.env_config.memory == "none"
    assert "Agent(" in repr(ppo) and "prior=\"none\"" in repr(ppo)
    # An EnvConfig with a field is that config under the field; it holds
    # its memory, so another one is refused; a bad field is refused as ever.
    assert underwater_nav.make_config("current_v", None, own).to_toml() == own.under("current_v").to_toml()
    assert underwater_nav.UnderwaterNavEnv("swirl", config=own).config.label == "swirl"
    with pytest.raises(TypeError, match="holds its memory"):
        underwater_nav.make_config("swirl", "estimate", own)
    with pytest.raises(underwater_nav.DisturbanceError, match="no-such-field"):
        own.under("no-such-field")


def test_actions_have_the_shape_of_the_observations():
    loaded = agent(PPO)
    rng = np.random.default_rng(0)
    batch = rng.uniform(-10.0, 10.0, (7, 4))
    actions = loaded.act(batch)
    assert actions.shape == (7, 2) and actions.dtype == np.float64
    # A row's action is the same in a batch of any size from 2 on (faer's
    # matrix products sum every row's inner dimension alike) ...
    for rows in range(2, 7):
        assert np.array_equal(loaded.act(batch[:rows]), actions[:rows])
        assert np.array_equal(loaded.act(batch[-rows:]), actions[-rows:])
    # ... and one observation, alone or as a batch of one, takes faer's
    # one-row product (dot products summed in another order): as in Rust,
    # it may differ from the batch's by float32 rounding (at most 1.8e-6 of
    # max(|action|, 1) over 2000 random rows of both fixtures), never more.
    for row in range(7):
        alone = loaded.act(batch[row])
        assert alone.shape == (2,)
        assert np.array_equal(loaded(batch[row : row + 1])[0], alone)
        assert np.all(np.abs(alone - actions[row]) <= 1e-5 * np.maximum(np.abs(actions[row]), 1.0))
    # The agent sees float32 (as in the Rust evaluation): float32 input
    # rounded the same way acts the same.
    assert np.array_equal(loaded.act(batch.astype(np.float32)), actions)
    # A different observation acts differently: the checks above could fail.
    assert not np.array_equal(actions[0], actions[1])
    assert loaded.act(np.zeros((0, 4))).shape == (0, 2)


@pytest.mark.parametrize("name", [PPO, AUTHORS, PROMOTED])
def test_the_parameters_rebuild_the_agent(name):
    loaded = agent(name)
    params = loaded.parameters()
    obs_dim = loaded.obs_dim
    assert sorted(params) == sorted(
        ["log_std"] + [f"{net}.{k}.{part}" for net in ("pi", "v") for k in range(3) for part in ("weight", "bias")]
    )
    assert params["pi.0.weight"].shape == (obs_dim, 64) and params["pi.2.bias"].shape == (1, 2)
    assert params["v.2.weight"].shape == (64, 1) and params["pi.0.weight"].dtype == np.float32
    assert np.array_equal(params["log_std"][0], loaded.log_std)
    # A NumPy forward pass of the documented layout gives the agent's mean
    # action up to float32 rounding (NumPy sums in its own order).
    observations = np.random.default_rng(2).uniform(-10.0, 10.0, (500, obs_dim)).astype(np.float32)
    hidden = observations
    for k in range(2):
        hidden = np.tanh(hidden @ params[f"pi.{k}.weight"] + params[f"pi.{k}.bias"])
    mean = hidden @ params["pi.2.weight"] + params["pi.2.bias"]
    actions = loaded.act(observations)
    assert np.allclose(mean, actions, rtol=1e-4, atol=1e-5)
    # Copies: changing one changes nothing in the agent.
    params["pi.2.bias"][:] = 100.0
    assert np.array_equal(loaded.act(observations), actions)


@pytest.mark.parametrize(
    ("observations", "message"),
    [
        (np.zeros(5), r"shape \[5\]; the agent observes 4 values, so expected \(4,\) or \(n, 4\)"),
        (np.zeros((3, 8)), r"shape \[3, 8\]"),
        (np.zeros((2, 2, 4)), r"shape \[2, 2, 4\]"),
        (np.array([[0.0, 1.0, 2.0, 3.0], [0.0, math.nan, 0.0, 0.0]]), "observation 1 holds a non-finite value .* at index 1"),
        (np.array([1e300, 0.0, 0.0, 0.0]), "observation 0 holds a non-finite value"),
    ],
)
def test_bad_observations_are_refused(observations, message):
    loaded = agent(PPO)
    with pytest.raises(ValueError, match=message):
        loaded.act(observations)
    with pytest.raises(ValueError, match=message.replace("Agent.act", "Sampler.act")):
        loaded.sampler().act(observations)


def test_an_action_that_overflows_is_refused_not_returned(tmp_path):
    # Finite weights of 3e38 load, and made actions of NaN and infinity.
    record = json.loads((FIXTURES / f"{AUTHORS}.json").read_text())
    del record["checksum"]  # an edit the checksum would refuse first
    layers = record["trainer"]["agent"]["pi_params"]["values"]
    for tensor in layers[1:]:
        tensor["data"] = [3e38] * len(tensor["data"])
    path = tmp_path / "overflowing.json"
    path.write_text(json.dumps(record))
    loaded = Agent.load(path)
    for observations in (np.ones(loaded.obs_dim), np.ones((3, loaded.obs_dim))):
        with pytest.raises(ValueError, match="action for observation 0 is not finite"):
            loaded.act(observations)
        with pytest.raises(ValueError, match="is not finite"):
            loaded.sampler().act(observations)


def test_a_sampler_draws_the_gaussian_from_its_seed():
    loaded = agent(PPO)
    observations = np.random.default_rng(1).uniform(-10.0, 10.0, (20_000, 4))
    first = loaded.sampler(seed=5).act(observations)
    assert np.array_equal(first, loaded.sampler(seed=5)(observations))
    assert not np.array_equal(first, loaded.sampler(seed=6).act(observations))
    # The same sampler goes on drawing: a second call differs from the first.
    sampler = loaded.sampler(seed=5)
    sampler.act(observations)
    assert not np.array_equal(sampler.act(observations), first)
    with pytest.raises(ValueError, match=r"seed must be in \[0, 2\*\*64\), got -1"):
        loaded.sampler(seed=-1)
    # (sample - mean) / std is a standard normal per component.
    noise = (first - loaded.act(observations)) / np.exp(loaded.log_std.astype(np.float64))
    assert np.all(np.abs(noise.mean(axis=0)) < 0.03)
    assert np.all(np.abs(noise.std(axis=0) - 1.0) < 0.03)
    # `Sampler` itself takes the public Agent, and names what it refuses.
    assert np.array_equal(underwater_nav.Sampler(loaded, 5).act(observations), first)
    with pytest.raises(TypeError, match="Sampler: `agent` must be an underwater_nav.Agent, got str"):
        underwater_nav.Sampler("agent.json")


def test_a_sampler_called_from_two_threads_at_once_says_so():
    import threading

    loaded = agent(PPO)
    observations = np.random.default_rng(1).uniform(-10.0, 10.0, (200_000, 4))
    shared = loaded.sampler(seed=5)
    done = threading.Event()

    def sampling() -> None:
        while not done.is_set():
            shared.act(observations)

    worker = threading.Thread(target=sampling)
    worker.start()
    refused = []
    try:
        for _ in range(2000):
            try:
                shared.act(observations[:1])
            except RuntimeError as err:
                refused.append(str(err))
                break
    finally:
        done.set()
        worker.join()
    assert refused, "no call ever met another thread's"
    assert "the sampler is in use by another thread" in refused[0]


def test_files_that_hold_no_agent_are_refused_naming_the_file(tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(AgentError, match="nowhere"):
        Agent.load(missing)
    # A job result is JSON but no checkpoint.
    with pytest.raises(AgentError, match=f"{PPO}.json.* not a checkpoint"):
        Agent.load(JOBS / f"{PPO}.json")
    garbage = tmp_path / "garbage.json"
    garbage.write_text("not json at all")
    with pytest.raises(AgentError, match="garbage.json"):
        Agent.load(garbage)
    # A checkpoint cut short, or changed by hand, fails its checks.
    text = (FIXTURES / f"{PPO}.json").read_text()
    torn = tmp_path / "torn.json"
    torn.write_text(text[: len(text) // 2])
    with pytest.raises(AgentError, match="torn.json"):
        Agent.load(torn)
    edited = tmp_path / "edited.json"
    edited.write_text(text.replace('"iterations":200', '"iterations":201', 1))
    with pytest.raises(AgentError, match="edited.json"):
        Agent.load(edited)
    # A run directory loads from its checkpoint.
    run = tmp_path / "run"
    run.mkdir()
    shutil.copy(FIXTURES / f"{PPO}.json", run / "checkpoint.json")
    assert np.array_equal(Agent.load(run).act(np.ones(4)), agent(PPO).act(np.ones(4)))
    empty = tmp_path / "empty-run"
    empty.mkdir()
    with pytest.raises(AgentError, match="empty-run"):
        Agent.load(empty)
    # A device is no file to read an agent from (it could be read forever).
    if Path("/dev/zero").exists():
        with pytest.raises(AgentError, match="/dev/zero: not a regular file"):
            Agent.load("/dev/zero")
    # AgentError is a ValueError.
    assert issubclass(AgentError, ValueError)


def test_a_sampler_acts_in_its_agents_environment_and_a_foreign_one_is_warned_of():
    # A sampler was taken for a plain policy: the default environment, no
    # prior, every episode timed out without a word.
    suite = Suite.load(REPO / "crates" / "experiments" / "tests" / "data" / "tiny_suite.toml")
    loaded = agent(PROMOTED)
    sampled = suite.evaluate(loaded, sampled=True)
    # `sampled=True` draws each field afresh; one sampler goes on through
    # the fields, so its first field is the same.
    first = next(iter(sampled))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert suite.evaluate(loaded.sampler())[first] == sampled[first]
        attacker = underwater_nav.AttackerEnv(loaded.sampler())
    assert attacker.vehicle.config == loaded.config("zero")
    # A config in place of its own replaces what its action means: where it
    # observes as many values, it ran without a word. Warned, naming the
    # keys.
    other = {key: value for key, value in loaded.env_config.to_dict().items() if key != "disturbance"}
    other["residual_scale"] = 0.125
    for run in (
        lambda: suite.evaluate(loaded, config=other),
        lambda: suite.evaluate(loaded.sampler(), config=other),
        lambda: underwater_nav.AttackerEnv(loaded, config=other),
    ):
        with pytest.warns(UserWarning, match="trained with residual_scale = 0.0625.*has residual_scale = 0.125"):
            run()
    # Its own config under another field: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        suite.evaluate(loaded, config=loaded.config("swirl"))
