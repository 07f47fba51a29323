"""Bad fields, memories and configs raise Python exceptions carrying the
Rust error's message; bad actions and misuse raise too."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import underwater_nav
from underwater_nav import ConfigError, DisturbanceError, UnderwaterNavEnv, UnderwaterNavVectorEnv, make_config


def test_the_exceptions_are_value_errors():
    assert issubclass(DisturbanceError, ConfigError) and issubclass(ConfigError, ValueError)
    assert DisturbanceError.__module__ == "underwater_nav"


# --- by name ---------------------------------------------------------------


def test_an_unknown_name_lists_the_known_ones():
    with pytest.raises(DisturbanceError) as err:
        make_config("hurricane")
    assert str(err.value) == (
        "unknown disturbance `hurricane`: expected one of swirl, current_v, current_h, constant, "
        "zero, or the path of a TOML file describing a field"
    )


@pytest.mark.parametrize("name", list(underwater_nav.PAPER_DISTURBANCES) + ["zero", "none"])
def test_every_name_the_rust_side_knows_is_accepted(name):
    assert make_config(name).label == name


# --- by dict and list ------------------------------------------------------

DICT_CASES = [
    ({"kind": "swirl", "b": 0.5, "x0": 5.0, "y0": 1.0, "z0": 3.0}, "unknown field `z0`"),
    ({"kind": "tornado", "b": 1}, "unknown variant `tornado`"),
    ({"kind": "current_v", "c": 1, "x0": 5}, "missing field `w`"),
    ({"b": 1}, "missing field `kind`"),
    ({"kind": "current_h", "c": 1, "y0": 5, "w": 0}, "current_h: parameter `w` (breadth) must be non-zero, got 0"),
    ({"kind": "swirl", "b": math.nan, "x0": 5, "y0": 1}, "swirl: parameter `b` must be finite, got NaN"),
    ({"kind": "constant", "a": 0.1, "alpha": -math.inf}, "constant: parameter `alpha` must be finite"),
    ({"kind": "swirl", "b": 500.0, "x0": 5, "y0": 1}, "swirl: parameter `b` must be at most 100 in size"),
    ({"kind": "current_v", "c": 1, "x0": 0, "w": 1e-5}, "current_v: parameter `w` must be at least 0.001 m in size"),
    (["swirl", {"kind": "current_v", "c": math.inf, "x0": 0, "w": 1}], "current_v: parameter `c` must be finite"),
    (["swirl", "whirlpool"], "unknown disturbance `whirlpool`"),
    ({"kind": "swirl", "b": "strong", "x0": 5, "y0": 1}, "invalid type"),
    ({"kind": "zero", "strength": 5}, "unknown field `strength`"),
]


@pytest.mark.parametrize(("description", "message"), DICT_CASES)
def test_a_bad_description_is_refused_by_name(description, message):
    with pytest.raises(DisturbanceError) as err:
        make_config(description)
    # `disturbance`, or the key inside it the error names (`disturbance.kind`).
    assert str(err.value).startswith("env config: `disturbance")
    assert message in str(err.value)
    # The same through gym.make and the vector env.
    with pytest.raises(DisturbanceError, match="env config: `disturbance"):
        gym.make(underwater_nav.ENV_ID, disturbance=description)
    with pytest.raises(DisturbanceError, match="env config: `disturbance"):
        UnderwaterNavVectorEnv(2, description)


def test_a_description_nested_too_deep_is_refused_not_a_crash():
    # Deep enough to exhaust the stack of a recursive reader (10000 levels
    # crashed the interpreter before the limit).
    for deep in ("zero", {"kind": "zero"}):
        for _ in range(10_000):
            deep = [deep]
        with pytest.raises(ValueError, match="nested more than 100 lists or dicts deep"):
            make_config(deep)
    nested = {"kind": "zero"}
    for _ in range(5_000):
        nested = {"kind": "sum", "fields": [nested]}
    with pytest.raises(ValueError, match="nested more than 100"):
        make_config(nested)
    # A sum of sums 40 deep is still a field.
    fine = "swirl"
    for _ in range(40):
        fine = {"kind": "sum", "fields": [fine, "zero"]}
    assert make_config(fine).disturbance_at(0.0, 0.0) == make_config("swirl").disturbance_at(0.0, 0.0)


def test_a_value_toml_cannot_hold_is_a_type_error():
    with pytest.raises(TypeError, match=r"disturbance\.b: None has no TOML equivalent"):
        make_config({"kind": "swirl", "b": None, "x0": 5, "y0": 1})


def test_numpy_scalars_read_as_numbers():
    config = make_config({"kind": "swirl", "b": np.float32(0.5), "x0": np.int64(5), "y0": 1}, {"history": np.int64(2)})
    assert config.obs_dim == 16
    assert config.disturbance_at(5.0, 2.0) == make_config("swirl").disturbance_at(5.0, 2.0)


def test_a_good_description_is_the_named_field():
    by_dict = make_config({"kind": "swirl", "b": 0.5, "x0": 5.0, "y0": 1.0})
    by_name = make_config("swirl")
    assert by_dict.to_toml() == by_name.to_toml()
    by_list = make_config(["swirl", {"kind": "constant", "a": 0.1, "alpha": 0.0}])
    dx, dy = by_list.disturbance_at(5.0, 2.0)
    assert abs(dx - 0.6) < 1e-15 and dy == 0.0


def test_a_list_reads_its_terms_as_they_read_alone(tmp_path: Path):
    """A term of a sum may be a file's path (str or Path), as the field alone
    may, from every entry point; a term that is no field is named."""
    field = tmp_path / "gulf.toml"
    field.write_text('kind = "constant"\na = 0.1\nalpha = 0.0\n')
    expected = make_config(["swirl", {"kind": "constant", "a": 0.1, "alpha": 0.0}])
    for term in (str(field), field):
        for terms in (["swirl", term], ("swirl", term), [["swirl"], [term]]):
            config = make_config(terms)
            assert config.label == "sum"
            assert config.disturbance_at(5.0, 2.0) == expected.disturbance_at(5.0, 2.0)
            # A sum of sums is written as such; it flies as the flat sum.
            if not isinstance(terms[0], list):
                assert config.to_toml() == expected.to_toml()
    for term in (str(field), field):
        assert make_config(config={"disturbance": ["swirl", term]}).to_toml() == expected.to_toml()
    assert make_config("zero").under(["swirl", field]).to_toml() == expected.to_toml()
    env = gym.make(underwater_nav.ENV_ID, disturbance=["swirl", field])
    assert env.unwrapped.config.to_toml() == expected.to_toml()
    missing = tmp_path / "missing.toml"
    for description in (["swirl", missing], {"disturbance": ["swirl", str(missing)]}):
        with pytest.raises(DisturbanceError) as err:
            if isinstance(description, dict):
                make_config(config=description)
            else:
                make_config(description)
        assert str(err.value).startswith(f"env config: `disturbance[1]`: disturbance file {missing} does not exist")
    with pytest.raises(DisturbanceError, match=r"`disturbance\[0\]\[1\]`: disturbance file .*bad\.toml, line 2"):
        bad = tmp_path / "bad.toml"
        bad.write_text('kind = "swirl"\nb = 1.0 x0 = 0.0\n')
        make_config([["zero", bad]])


# --- by TOML path ----------------------------------------------------------

# The cases of `a_bad_key_is_reported_on_its_own_line` and
# `bad_disturbances_say_what_is_wrong` in crates/disturbances/src/files.rs.
FILE_CASES = [
    (
        'kind = "sum"\n\n[[fields]]\nkind = "constant"\na = 0.1\nalph = 0.3\n',
        "line 6, column 1: unknown field `alph`",
    ),
    (
        'kind = "sum"\n\n[[fields]]\nkind = "current_v"\nc = 1.0\nx0 = 0.0\nw = 3.0\n\n'
        '[[fields]]\nkind = "current_h"\nw = 0.0\nc = 1.0\ny0 = 2.0\n',
        "line 11, column 1: current_h: parameter `w` (breadth) must be non-zero",
    ),
    ('kind = "swirl"\nx0 = 0.0\ny0 = 0.0\nb = nan\n', "line 4, column 1: swirl: parameter `b` must be finite, got NaN"),
    ('kind = "swirl"\nb = 1.0\nx0 = 0.0\n', "missing field `y0`"),
    ('kind = "swirl"\nb = 1.0 x0 = 0.0\n', "line 2"),
]


@pytest.mark.parametrize(("text", "message"), FILE_CASES)
@pytest.mark.parametrize("as_path", [False, True])
def test_a_bad_file_is_refused_naming_file_line_and_key(tmp_path: Path, text, message, as_path):
    path = tmp_path / "mixture.toml"
    path.write_text(text)
    with pytest.raises(DisturbanceError) as err:
        make_config(path if as_path else str(path))
    assert str(err.value).startswith(f"disturbance file {path}, ")
    assert message in str(err.value)


def test_a_missing_file_is_called_missing():
    with pytest.raises(DisturbanceError, match="^disturbance file no/such/file.toml does not exist"):
        make_config("no/such/file.toml")
    with pytest.raises(DisturbanceError, match="does not exist"):
        make_config(Path("gulf.toml"))


def test_a_good_file_steps_as_its_dict(tmp_path: Path):
    path = tmp_path / "gulf.toml"
    path.write_text('kind = "current_h"\nc = 2.0\ny0 = -1.0\nw = 4.0\n')
    by_file = UnderwaterNavEnv(path)
    assert by_file.config.label == "gulf"
    by_dict = UnderwaterNavEnv({"kind": "current_h", "c": 2.0, "y0": -1.0, "w": 4.0})
    for env in (by_file, by_dict):
        env.reset(options={"start": (1.0, -1.0, 0.0, 0.0)})
    for _ in range(20):
        a = by_file.step((0.3, -0.2))[0]
        b = by_dict.step((0.3, -0.2))[0]
        assert np.array_equal(a, b)
    assert by_file.state[2] > 0.0  # the current pushes along +x


# --- memories and the other keys --------------------------------------------

CONFIG_CASES = [
    ({"memory": "states"}, "env config: `memory`: unknown memory `states`"),
    ({"memory": {"history": 0}}, "`memory.history` must be in 1..=8, got 0"),
    ({"memory": {"history": 9}}, "`memory.history` must be in 1..=8, got 9"),
    ({"memory": {"depth": 2}}, "unknown memory key `depth`"),
    ({"memory": 3}, "a memory: false, true"),
    ({"config": {"dt": 0}}, "env config: `dt` must be in (0, 10] seconds, got 0"),
    ({"config": {"friction": -1.0}}, "env config: `friction` must be in [0, 100] per second, got -1"),
    ({"config": {"max_episode_steps": 0}}, "env config: `max_episode_steps` must be in 1..=1000000, got 0"),
    ({"config": {"max_episode_steps": -1}}, "env config: `max_episode_steps`: invalid value: integer `-1`"),
    ({"config": {"dtt": 0.1}}, "env config: unknown field `dtt`, expected one of `dt`"),
    ({"config": {"randomized_disturbance": {"magnitude": [2, 1]}}}, "env config: `randomized_disturbance`: "),
    ({"config": {"randomized_disturbance": {"magnitud": [0, 1]}}}, "unknown field `magnitud`"),
    (
        {"config": {"randomized_disturbance": {"magnitude": [1e100, 1e100]}}},
        "`magnitude` must be [low, high] with 0 ≤ low ≤ high ≤ 100, got [1e100, 1e100]",
    ),
    ({"config": {"randomized_disturbance": {"arena": 1e308}}}, "`arena` must be from 0 to 10000 m, got 1e308"),
    (
        {"disturbance": "swirl", "config": {"randomized_disturbance": {}}},
        "disturbance `swirl` given with `randomized_disturbance`, which draws every episode's field itself",
    ),
    # "zero" is a field too: with domain randomisation it was dropped.
    (
        {"disturbance": "zero", "config": {"randomized_disturbance": {}}},
        "disturbance `zero` given with `randomized_disturbance`",
    ),
    (
        {"config": {"disturbance": "zero", "randomized_disturbance": {}}},
        "disturbance `zero` given with `randomized_disturbance`",
    ),
]


@pytest.mark.parametrize(("kwargs", "message"), CONFIG_CASES)
def test_a_bad_memory_or_key_is_a_config_error(kwargs, message):
    with pytest.raises(ConfigError) as err:
        make_config(**kwargs)
    assert not isinstance(err.value, DisturbanceError)
    assert message in str(err.value)


def test_a_config_dict_may_hold_the_disturbance_but_not_twice():
    assert make_config(config={"disturbance": "swirl", "memory": True}).obs_dim == 8
    with pytest.raises(ConfigError, match="given both"):
        make_config("swirl", config={"disturbance": "swirl"})


# --- actions and misuse ------------------------------------------------------


def test_a_bad_action_is_refused():
    env = UnderwaterNavEnv("swirl")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"NavEnv::step: action \[NaN, 0.0\] is not finite"):
        env.step((math.nan, 0.0))
    with pytest.raises(ValueError, match="holds 3 values, expected 2"):
        env.step((0.0, 0.0, 0.0))
    # Shapes and types that are not two numbers, named as such.
    for action in (np.array(0.5), np.zeros((1, 2))):
        with pytest.raises(ValueError, match=r"NavEnv::step: the action has shape \[.*\], expected two numbers"):
            env.step(action)
    for action in (None, "ab", object()):
        with pytest.raises((TypeError, ValueError), match="NavEnv::step: the action (must be|has shape .*, expected) two numbers"):
            env.step(action)
    envs = UnderwaterNavVectorEnv(3, "swirl")
    envs.reset(seed=0)
    for actions in (np.zeros(6), np.zeros((3, 3)), [[0.0, 1.0]] * 2, None):
        with pytest.raises(ValueError, match=r"BatchEnv::step: actions have shape \[.*\], expected \(n_envs, 2\) = \(3, 2\)"):
            envs.step(actions)
    with pytest.raises(TypeError, match=r"BatchEnv::step: actions must be numbers, \(n_envs, 2\) = \(3, 2\)"):
        envs.step([["a", "b"]] * 3)
    with pytest.raises(ValueError, match="not finite"):
        env.reset(options={"start": (0.0, math.inf, 0.0, 0.0)})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"state": (0.0, 0.0, 0.0, 0.0)})


def test_the_baseline_refuses_a_position_that_is_not_finite():
    with pytest.raises(ValueError, match=r"baseline_action: the position \(NaN, 0\) is not finite"):
        underwater_nav.baseline_action([math.nan, 0.0])
    observations = np.zeros((3, 4))
    observations[2, 1] = math.inf
    with pytest.raises(ValueError, match="baseline_actions: the position of observation 2 is not finite"):
        underwater_nav.baseline_actions(observations)


def test_starts_beyond_the_range_of_a_starts_file_are_refused():
    env = UnderwaterNavEnv("swirl")
    for start in ((1e4, 0.0, 0.0, 0.0), (0.0, -1000.5, 0.0, 0.0), (0.0, 0.0, 0.0, 101.0)):
        with pytest.raises(ValueError, match=r"NavEnv::reset_to: start .* is out of range: positions within 1000 m"):
            env.reset(options={"start": start})
    env.reset(options={"start": (1000.0, -1000.0, 100.0, -100.0)})  # the edge is in range
    envs = UnderwaterNavVectorEnv(2, "swirl")
    envs.reset(seed=0)
    before = envs._batch.observations().copy()
    with pytest.raises(ValueError, match="BatchEnv::reset_env_to: start .* of environment 1 is out of range"):
        envs.reset(options={"starts": [(0.0, 0.0, 0.0, 0.0), (0.0, 2e3, 0.0, 0.0)]})
    assert np.array_equal(envs._batch.observations(), before)  # nothing moved


def test_the_vector_env_steps_only_after_a_reset():
    envs = UnderwaterNavVectorEnv(2, "swirl")
    with pytest.raises(RuntimeError, match="UnderwaterNavVectorEnv.step: call reset first"):
        envs.step(np.zeros((2, 2)))
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2)))


def test_stepping_a_finished_episode_is_refused():
    env = UnderwaterNavEnv(config={"max_episode_steps": 1})
    env.reset(seed=0)
    assert env.step((1.0, 0.0))[3]
    with pytest.raises(RuntimeError, match="the episode is over"):
        env.step((1.0, 0.0))
    never_reset = UnderwaterNavEnv()
    with pytest.raises(RuntimeError, match="call reset first"):
        never_reset.step((1.0, 0.0))
