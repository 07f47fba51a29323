"""The held-out suite from Python: the committed robustness measurement of
the baseline replays episode for episode, and bad suite files are refused
with the file and the key."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
import pytest

import underwater_nav
from conftest import REPO
from underwater_nav.suite import Suite, committed_lengths, steps_behind

HELDOUT = REPO / "configs" / "heldout.toml"
JOBS = REPO / "results" / "quick" / "jobs"
FIELDS_CSV = REPO / "results" / "quick" / "robustness_fields.csv"


def test_the_suite_file_reads_as_the_rust_sweep_reads_it():
    suite = Suite.load(HELDOUT)
    assert suite.name == "heldout"
    assert len(suite.fields) == 40 and suite.fields[0][0] == "swirl-1"
    assert (suite.start_seed, suite.start_count) == (20261216, 100)
    starts = suite.starts()
    assert starts.shape == (100, 4)
    assert np.all(np.abs(starts[:, :2]) <= 10.0) and np.all(np.abs(starts[:, 2:]) <= 2.0)
    # The same seed draws the same starts; another seed others.
    assert np.array_equal(starts, suite.starts())
    other = underwater_nav.make_config().sample_starts(suite.start_seed + 1, 100)
    assert not np.array_equal(starts, other)


def test_the_baseline_on_the_heldout_suite_replays_the_committed_measurement():
    suite = Suite.load(HELDOUT)
    mine = suite.evaluate(underwater_nav.baseline_actions)
    committed = committed_lengths(JOBS / "baseline-suite.json")
    assert list(mine) == list(committed) == [name for name, _ in suite.fields]
    for name, outcome in mine.items():
        assert np.array_equal(outcome.lengths, committed[name].lengths), name
        assert np.array_equal(outcome.reached, committed[name].reached), name
    # Compared whole, as a user would (`==` of two results raised "the truth
    # value of an array is ambiguous").
    assert mine == committed
    first = next(iter(mine))
    changed = dict(mine, **{first: type(mine[first])(mine[first].lengths + 1, mine[first].reached)})
    assert changed != committed and mine[first] != changed[first]
    assert mine[first] != "not outcomes"
    # Steps behind the oracle, as the committed Robustness table gives them.
    behind = steps_behind(mine, committed_lengths(JOBS / "oracle-suite.json"))
    with FIELDS_CSV.open() as file:
        rows = [r for r in csv.DictReader(file) if r["method"] == "baseline" and r["actions"] == "deterministic"]
    assert len(rows) == 40
    for row in rows:
        assert behind[row["field"]] == float(row["behind_oracle"]), row["field"]
        assert mine[row["field"]].success_rate == pytest.approx(float(row["success_rate"]), abs=1e-12)


def test_a_policy_that_is_not_the_baseline_scores_otherwise():
    # The measurement sees the policy: in a weak swirl (b = -0.117), where
    # the baseline arrives from 99 of 100 starts, always heading along +x
    # arrives from few of them.
    suite = Suite.load(HELDOUT)
    weak = [(name, field) for name, field in suite.fields if name == "swirl-3"]
    small = Suite(name="one", fields=weak, start_seed=suite.start_seed, start_count=20)
    east = small.evaluate(lambda observations: np.tile([1.0, 0.0], (len(observations), 1)))
    baseline = small.evaluate(underwater_nav.baseline_actions)
    assert east["swirl-3"].mean_length > baseline["swirl-3"].mean_length + 20
    assert east["swirl-3"].success_rate < baseline["swirl-3"].success_rate
    assert len(east["swirl-3"].lengths) == 20


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = 'x'\n[starts]\ncount = 10\nseed = 1\n", "at least one"),
        ("name = 'x y'\n[starts]\ncount = 10\nseed = 1\n", "`name` must be letters"),
        ("name = 'x'\n[starts]\ncount = 0\nseed = 1\n[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n", "starts.count"),
        ("name = 'x'\n[starts]\ncount = 5\nseed = -1\n[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n", "starts.seed"),
        ("name = 'x'\ncolour = 1\n", "unknown keys \\['colour'\\]"),
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n"
            "[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n",
            "listed twice",
        ),
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\n"
            "disturbance = { kind = 'swirl', b = 1e9, x0 = 0.0, y0 = 0.0 }\n",
            "field `a`: ",
        ),
        ("name = \n", "not a suite file"),
        # What the Rust sweep refuses, refused alike.
        (
            "name = 'x'\n[starts]\ncount = 2000000\nseed = 1\n[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n",
            r"starts.count must be an integer in 1..=1000000, got 2000000",
        ),
        (
            "name = 'x'\n[generator]\nseed = 1\nper_family = 0\n[starts]\ncount = 5\nseed = 1\n"
            "[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n",
            r"`generator.per_family` must be in 1..=10000, got 0",
        ),
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\ndisturbance = 'fields/mine.toml'\n",
            "field `a`: unknown disturbance `fields/mine.toml`",
        ),
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\n"
            "disturbance = { kind = 'zero', b = 3.0 }\n",
            "unknown field `b`",
        ),
        # Nor a file inside a sum, as a list or a table of kind "sum".
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\n"
            "disturbance = ['swirl', ['zero', '/etc/passwd']]\n",
            "field `a`: unknown disturbance `/etc/passwd`: .*\\(a suite names fields, never files\\)",
        ),
        (
            "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\n"
            "disturbance = { kind = 'sum', fields = ['swirl', 'fields/mine.toml'] }\n",
            "field `a`: unknown disturbance `fields/mine.toml`",
        ),
        # Nesting beyond what Python reads is a clear refusal.
        ("name = 'x'\nfields = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
    ],
)
def test_bad_suite_files_are_refused_naming_the_file(tmp_path, text, message):
    path = tmp_path / "suite.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        Suite.load(path)
    assert str(path) in str(info.value)


def test_a_suite_file_reads_past_a_byte_order_mark_and_refuses_other_encodings(tmp_path):
    text = "name = 'x'\n[starts]\ncount = 5\nseed = 1\n[[fields]]\nname = 'a'\ndisturbance = 'swirl'\n"
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert Suite.load(path).fields == [("a", "swirl")]
    path = tmp_path / "latin1.toml"
    path.write_bytes(text.replace("'a'", "'\xe9'").encode("latin-1"))
    with pytest.raises(ValueError, match="latin1.toml: not a suite file: not UTF-8"):
        Suite.load(path)


def test_devices_pipes_and_huge_files_are_refused_before_they_are_read(tmp_path):
    # /dev/zero would be read until the memory is full, a pipe waits for a
    # writer forever: both are refused, as the Rust tools refuse them.
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    for path in (Path("/dev/zero"), fifo, tmp_path):
        with pytest.raises(ValueError, match="not a regular file") as info:
            Suite.load(path)
        assert str(path) in str(info.value)
        with pytest.raises(ValueError, match="not a regular file"):
            committed_lengths(path)
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as file:
        file.truncate(underwater_nav._core.MAX_INPUT_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ValueError, match="larger than the 256 MiB"):
        Suite.load(huge)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fields": [("a", "swirl"), ("a", "zero")]}, "field name `a` is listed twice"),
        ({"fields": []}, "at least one field"),
        ({"start_count": 0}, r"starts.count must be an integer in 1..=1000000"),
        ({"start_count": 10**12}, r"starts.count must be an integer in 1..=1000000"),
        ({"start_seed": -1}, r"starts.seed must be in \[0, 2\*\*64\), got -1"),
        ({"name": "a b"}, "`name` must be letters"),
        ({"fields": [("a", "whirlpool")]}, "unknown disturbance `whirlpool`"),
        ({"fields": [("a", ["swirl", Path("gulf.toml")])]}, "unknown disturbance `gulf.toml`"),
        ({"fields": {"a": "swirl"}}, "fields must be a list of \\(name, disturbance\\) pairs, got a dict"),
    ],
)
def test_a_suite_made_in_python_is_checked_as_a_file_is(kwargs, message):
    made = {"name": "x", "fields": [("a", "swirl")], "start_seed": 1, "start_count": 3} | kwargs
    with pytest.raises(ValueError, match=message):
        Suite(**made)


def test_committed_lengths_refuses_what_holds_no_suite(tmp_path):
    path = tmp_path / "job.json"
    path.write_text('{"robustness": null}')
    with pytest.raises(ValueError, match="no suite record"):
        committed_lengths(path)
    path.write_text('{"robustness": {"suite": []}}')
    with pytest.raises(ValueError, match="`robustness.suite` is empty"):
        committed_lengths(path)
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ValueError, match="job.json: not a job result: its values are nested too deeply"):
        committed_lengths(path)
    with pytest.raises(ValueError, match="'deterministic' or 'stochastic'"):
        committed_lengths(JOBS / "oracle-suite.json", actions="mean")
    with pytest.raises(ValueError, match="more than"):
        underwater_nav.make_config().sample_starts(0, 10**9)


@pytest.mark.parametrize(
    "policy",
    [lambda o: np.zeros((1, 2)), lambda o: np.zeros(2), lambda o: 0.0, lambda o: np.zeros((len(o), 3))],
)
def test_a_policy_of_the_wrong_shape_is_refused_not_broadcast(policy):
    small = Suite("x", [("a", "swirl")], 1, 5)
    with pytest.raises(ValueError, match=r"the policy returned actions of shape .* for 5 observations; expected \(5, 2\)"):
        small.evaluate(policy)


def test_a_memory_given_beside_a_prior_reaches_the_starts_and_the_envs():
    # The prior needs the estimate in memory: given as the env takes it,
    # apart from the config, it is the same measurement as inside it.
    suite = Suite("s", [("a", "swirl"), ("b", "current_v")], 0, 10)

    def zero(observations):
        return np.zeros((len(observations), 2))

    apart = suite.evaluate(zero, memory="estimate", config={"prior": "compensator"})
    inside = suite.evaluate(zero, config={"prior": "compensator", "memory": "estimate"})
    plain = suite.evaluate(zero, memory="estimate")
    assert list(apart) == ["a", "b"]
    for name in apart:
        assert np.array_equal(apart[name].lengths, inside[name].lengths), name
    # The prior flies: heading along +x alone does far worse.
    assert sum(apart[n].lengths.sum() for n in apart) < sum(plain[n].lengths.sum() for n in plain)
    assert np.array_equal(suite.starts({"prior": "compensator"}, "estimate"), suite.starts())


def test_a_users_policy_is_scored_on_the_paper_test_starts_as_the_rust_evaluation_scores_it():
    import json

    from conftest import read_starts

    starts = underwater_nav.paper_test_starts()
    # The committed starts, built into the extension.
    assert starts.shape == (100, 4) and starts.dtype == np.float64
    assert np.array_equal(starts, np.array(read_starts()))
    outcomes = underwater_nav.evaluate_starts(underwater_nav.baseline_actions, starts, "swirl")
    committed = json.loads((JOBS / "baseline-swirl.json").read_text())["evaluations"][0]["test_deterministic"]
    assert outcomes.lengths.tolist() == committed["lengths"]
    assert outcomes.reached.tolist() == committed["reached"]
    # The paper's score, as the README and the tables give it.
    returns = outcomes.discounted_returns()
    assert f"{returns.mean():.3f} ± {returns.std():.2f}" == "-79.117 ± 25.15"
    assert underwater_nav.PAPER_GAMMA == 0.9999
    # -Σ_{t<L} γ^t, summed (the closed form differs in the last bits).
    assert np.allclose(returns, -(1.0 - 0.9999**outcomes.lengths) / (1.0 - 0.9999), rtol=1e-12, atol=0.0)
    # A float32 policy sees float32 observations; the episodes are its own.
    seen = []

    def float32_policy(observations):
        seen.append(observations.dtype)
        return underwater_nav.baseline_actions(observations.astype(np.float64))

    underwater_nav.evaluate_starts(float32_policy, starts[:5], "swirl", dtype=np.float32)
    assert set(seen) == {np.dtype(np.float32)}
    suite = Suite("s", [("swirl", "swirl")], start_seed=1, start_count=3)
    seen.clear()
    suite.evaluate(float32_policy, dtype=np.float32)
    assert set(seen) == {np.dtype(np.float32)}
    # Bad lengths and starts are refused by name.
    with pytest.raises(ValueError, match="a length must be a whole number of steps"):
        underwater_nav.discounted_returns([3, -1])
    with pytest.raises(ValueError, match="one-dimensional"):
        underwater_nav.discounted_returns([[3]])
    for bad in ([2.5], [True, False], ["3"]):
        with pytest.raises(ValueError, match="lengths must be whole numbers of steps"):
            underwater_nav.discounted_returns(bad)
    with pytest.raises(ValueError, match=f"in 0..={2**32 - 1}, got {2**63 + 5}"):
        underwater_nav.discounted_returns(np.array([2**63 + 5], dtype=np.uint64))
    assert underwater_nav.discounted_returns([]).shape == (0,)
    # Under domain randomisation the fields come from `seed`: the same call,
    # the same episodes; another seed, other fields.
    randomising = {"config": {"randomized_disturbance": {}}}
    runs = [
        underwater_nav.evaluate_starts(underwater_nav.baseline_actions, starts[:20], **randomising, seed=seed)
        for seed in (0, 0, 1)
    ]
    assert runs[0] == runs[1] and runs[0] != runs[2]
    with pytest.raises(ValueError, match=r"starts must be rows \(x, y, v_x, v_y\)"):
        underwater_nav.evaluate_starts(underwater_nav.baseline_actions, starts[:, :3], "swirl")
