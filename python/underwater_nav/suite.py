"""Held-out field suites from Python: the robustness measurement of the Rust
sweep (``cargo xtask reproduce``'s Robustness tables) for your own agent.

A suite file (``configs/heldout.toml``, drawn by ``cargo xtask suite``)
names fields beyond the paper's four and a seed for fresh starts.
:meth:`Suite.evaluate` scores a policy on every field from those starts, as
the Rust evaluation does (every start to its episode's end, the same starts
bit for bit), and :func:`committed_lengths` reads the same record from a
committed job result, the oracle's among them, so that a policy's mean
steps behind the oracle per field is one subtraction:

>>> import numpy as np
>>> import underwater_nav
>>> from underwater_nav.suite import Suite, committed_lengths, steps_behind
>>> suite = Suite.load("../configs/heldout.toml")                 # doctest: +SKIP
>>> mine = suite.evaluate(underwater_nav.baseline_actions)        # doctest: +SKIP
>>> oracle = committed_lengths("../results/quick/jobs/oracle-suite.json")  # doctest: +SKIP
>>> round(steps_behind(mine, oracle)["swirl-1"], 2)               # doctest: +SKIP
21.13
"""

from __future__ import annotations

import json
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import _core
from ._core import PAPER_DISTURBANCES, EnvConfig, read_input
from .agent import Agent, own_config, warn_unless_its_own
from .envs import check_seed, make_config
from .vector import UnderwaterNavVectorEnv

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

NAME = re.compile(r"[A-Za-z0-9_.-]+")
"""What a suite's field names are made of, matched whole (``fullmatch``:
the Rust `Suite::validate`'s rule; the suite's own name has no `.`)."""

MAX_EPISODES = 10_000_000
"""The most episodes (fields × starts) a suite may hold, as in Rust."""


@dataclass(frozen=True, eq=False)
class Outcomes:
    """One field's episodes: their lengths (steps; the return is minus the
    length) and whether each reached the goal, in the order of the starts.
    Two are equal when both arrays are (``mine == committed``; the
    dataclass's own ``==`` raised "the truth value of an array is
    ambiguous")."""

    lengths: np.ndarray
    reached: np.ndarray

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Outcomes):
            return NotImplemented
        return bool(np.array_equal(self.lengths, other.lengths) and np.array_equal(self.reached, other.reached))

    __hash__ = None  # type: ignore[assignment]  # equal by arrays, which do not hash

    @property
    def mean_length(self) -> float:
        """The mean length (minus the mean undiscounted return)."""
        return float(np.sum(self.lengths)) / len(self.lengths)

    @property
    def success_rate(self) -> float:
        """The share of episodes that reached the goal."""
        return float(np.sum(self.reached)) / len(self.reached)

    def discounted_returns(self) -> np.ndarray:
        """Each episode's discounted return (γ = ``PAPER_GAMMA``, 0.9999),
        the paper's score, bit for bit as the Rust evaluation's: their mean
        and population std (``np.std``) are the tables' ``mean ± std``."""
        return discounted_returns(self.lengths)


def discounted_returns(lengths: Any) -> np.ndarray:
    """The discounted return (γ = ``PAPER_GAMMA``, -1 a step) of an episode
    of each of ``lengths`` steps (integers, one-dimensional), bit for bit as
    the Rust evaluation's: the paper's score of an episode. ``ValueError``
    for anything but whole numbers of steps."""
    array = np.asarray(lengths)
    if array.size == 0:
        return np.zeros(0)
    if array.dtype == np.bool_ or not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"discounted_returns: lengths must be whole numbers of steps, got {array.dtype} values")
    low, high = int(array.min()), int(array.max())
    if low < 0 or high > 2**32 - 1:
        raise ValueError(
            f"discounted_returns: a length must be a whole number of steps in 0..={2**32 - 1}, "
            f"got {low if low < 0 else high}"
        )
    return _core.discounted_returns(array)


MAX_STARTS = 1_000_000
"""The most starts a suite may have, as in Rust (`Suite::MAX_STARTS`)."""

MAX_PER_FAMILY = 10_000
"""The most fields of each family a suite's generator may draw, as in Rust."""

NAMED_FIELDS = (*PAPER_DISTURBANCES, "zero", "none")
"""The fields a suite may name by a string (the Rust `Field::named`); any
other field is a table (a dict)."""


def check_suite_name(name: Any) -> None:
    """``ValueError`` unless ``name`` is letters, digits, ``-`` or ``_``."""
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ValueError(f"`name` must be letters, digits, - or _, got {name!r}")


@dataclass(frozen=True)
class Suite:
    """A held-out field suite: its name, its fields (name and disturbance: a
    paper field's name or a field's table, as a suite file holds them), and
    its starts' seed and count. Checked as the Rust ``Suite::validate``
    checks one (``ValueError`` otherwise), whether read by :meth:`load` or
    made here."""

    name: str
    fields: list[tuple[str, Any]]
    start_seed: int
    start_count: int

    def __post_init__(self) -> None:
        check_suite_name(self.name)
        check_seed(self.start_seed, "starts.seed")
        count = self.start_count
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_STARTS:
            raise ValueError(f"starts.count must be an integer in 1..={MAX_STARTS}, got {count!r}")
        if not isinstance(self.fields, (list, tuple)):
            raise ValueError(
                f"fields must be a list of (name, disturbance) pairs, got a {type(self.fields).__name__}"
            )
        if not self.fields:
            raise ValueError("a suite needs at least one field")
        seen: set[str] = set()
        for i, entry in enumerate(self.fields, start=1):
            if not isinstance(entry, (list, tuple)) or len(entry) != 2:
                raise ValueError(f"field {i} must be a (name, disturbance) pair, got {entry!r}")
            field_name, disturbance = entry
            if not isinstance(field_name, str) or not NAME.fullmatch(field_name):
                raise ValueError(f"field {i}: `name` must be letters, digits, -, _ or ., got {field_name!r}")
            if field_name in seen:
                raise ValueError(f"field name `{field_name}` is listed twice")
            seen.add(field_name)
            if disturbance is None:
                # A suite's field is named: `None` is no field at all.
                raise ValueError(
                    f"field `{field_name}`: the disturbance is None: expected one of "
                    "swirl, current_v, current_h, constant, zero, or a field's table"
                )
            named_file = _file_named_in(disturbance)
            if named_file is not None:
                # A suite names fields, never files (Rust reads no path
                # here), nor inside a sum.
                raise ValueError(
                    f"field `{field_name}`: unknown disturbance `{named_file}`: expected one of "
                    "swirl, current_v, current_h, constant, zero, or a field's table (a suite names "
                    "fields, never files)"
                )
            try:
                make_config(disturbance)
            except (ValueError, TypeError) as err:
                raise ValueError(f"field `{field_name}`: {err}") from err
        if len(self.fields) * count > MAX_EPISODES:
            raise ValueError(f"{len(self.fields)} fields × {count} starts is more than {MAX_EPISODES} episodes")

    @classmethod
    def load(cls, path: str | Path) -> Suite:
        """The suite in the TOML file ``path``; ``ValueError`` naming the
        file and the key for anything the Rust sweep would refuse (each
        field's disturbance is checked by the Rust side, with its message)."""
        path = Path(path)
        try:
            data = read_input(path)
        except OSError as err:
            raise ValueError(f"{path}: cannot read the suite: {err}") from err
        try:
            # A byte-order mark is read past, as the Rust reader does.
            text = data.decode("utf-8").removeprefix("\ufeff")
        except UnicodeDecodeError as err:
            raise ValueError(f"{path}: not a suite file: not UTF-8 text ({err})") from err
        try:
            table = tomllib.loads(text)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"{path}: not a suite file: {err}") from err
        except RecursionError as err:
            raise ValueError(f"{path}: not a suite file: its values are nested too deeply to read") from err
        unknown = set(table) - {"name", "generator", "starts", "fields"}
        if unknown:
            raise ValueError(f"{path}: unknown keys {sorted(unknown)} (a suite has name, generator, starts, fields)")
        try:
            check_suite_name(table.get("name"))
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from err
        starts = table.get("starts")
        if not isinstance(starts, dict) or set(starts) != {"count", "seed"}:
            raise ValueError(f"{path}: [starts] must hold exactly `count` and `seed`, got {starts!r}")
        generator = table.get("generator")
        if generator is not None:
            if not isinstance(generator, dict) or set(generator) != {"seed", "per_family"}:
                raise ValueError(f"{path}: [generator] must hold exactly `seed` and `per_family`, got {generator!r}")
            try:
                check_seed(generator["seed"], "generator.seed")
            except ValueError as err:
                raise ValueError(f"{path}: {err}") from err
            per_family = generator["per_family"]
            if isinstance(per_family, bool) or not isinstance(per_family, int) or not 1 <= per_family <= MAX_PER_FAMILY:
                raise ValueError(f"{path}: `generator.per_family` must be in 1..={MAX_PER_FAMILY}, got {per_family!r}")
        entries = table.get("fields")
        if not isinstance(entries, list) or not entries:
            raise ValueError(f"{path}: a suite needs at least one [[fields]] entry")
        fields: list[tuple[str, Any]] = []
        for i, entry in enumerate(entries, start=1):
            if not isinstance(entry, dict) or set(entry) != {"name", "disturbance"}:
                raise ValueError(f"{path}: field {i} must hold exactly `name` and `disturbance`, got {entry!r}")
            fields.append((entry["name"], entry["disturbance"]))
        try:
            return cls(name=table["name"], fields=fields, start_seed=starts["seed"], start_count=starts["count"])
        except ValueError as err:
            raise ValueError(f"{path}: {err}") from err

    def starts(self, config: dict[str, Any] | EnvConfig | None = None, memory: Any = None) -> np.ndarray:
        """The suite's starts, ``(start_count, 4)`` rows ``(x, y, v_x,
        v_y)``, under the start distribution of ``config`` (the paper's by
        default; with ``memory``, as the environment takes them, which a
        prior in ``config`` may need): the Rust ``Suite::starts``, bit for
        bit."""
        return make_config(None, memory, config).sample_starts(self.start_seed, self.start_count)

    def evaluate(
        self,
        policy: Callable[[np.ndarray], Any],
        memory: Any = None,
        config: dict[str, Any] | EnvConfig | None = None,
        sampled: bool = False,
        dtype: Any = np.float64,
    ) -> dict[str, Outcomes]:
        """Every field's :class:`Outcomes` for ``policy`` from the suite's
        starts, as the Rust robustness measurement runs its agents.

        ``policy`` maps a batch of observations (``n × obs_dim``, float64,
        or ``dtype``'s: ``np.float32`` for a network trained on float32
        observations) to actions (``n × 2``); it is called once a step with the
        observations of the episodes still running, in the order of the
        starts (:func:`first_episodes`). ``memory`` and ``config`` are the
        environment's (the field is the suite's); a trained :class:`Agent`
        acts in its own (``env_config``) unless they say otherwise, so
        ``suite.evaluate(agent)`` is the Rust sweep's measurement of it with
        mean actions, episode for episode, and ``suite.evaluate(agent,
        sampled=True)`` with sampled ones (a fresh ``agent.sampler()`` for
        every field, seeded with ``EVAL_NOISE_SEED``, as in Rust)."""
        if sampled and not isinstance(policy, Agent):
            raise ValueError("sampled=True needs an Agent (it samples from agent.sampler(), afresh for every field)")
        if config is None and memory is None:
            # An agent's, or its sampler's agent's, own environment.
            config = own_config(policy)
        warn_unless_its_own(policy, make_config(None, memory, config), "Suite.evaluate")
        starts = self.starts(config, memory)
        outcomes: dict[str, Outcomes] = {}
        for name, disturbance in self.fields:
            envs = UnderwaterNavVectorEnv(
                len(starts), disturbance=disturbance, memory=memory, config=config, dtype=dtype
            )
            acting = policy.sampler() if sampled and isinstance(policy, Agent) else policy
            outcomes[name] = first_episodes(
                envs,
                starts,
                lambda observations, running: envs.step(running_actions(acting, observations, running)),
            )
        return outcomes


def evaluate_starts(
    policy: Callable[[np.ndarray], Any],
    starts: Any,
    disturbance: Any = None,
    memory: Any = None,
    config: dict[str, Any] | EnvConfig | None = None,
    dtype: Any = np.float64,
    seed: int = 0,
) -> Outcomes:
    """The :class:`Outcomes` of one episode of ``policy`` from each of
    ``starts`` (``n × 4`` rows ``(x, y, v_x, v_y)``, such as
    :func:`paper_test_starts`) under ``disturbance``, as the Rust
    evaluation runs them: ``policy`` maps the running episodes'
    observations (``dtype``, float64 by default) to their actions, once a
    step (:func:`first_episodes`). ``outcomes.discounted_returns()`` gives
    the paper's score of each episode. A trained :class:`Agent` acts in its
    own environment unless ``memory`` or ``config`` say otherwise (a
    warning names a key that changes what it observes or does). ``seed``
    seeds the environments' RNGs (stream ``i`` of it for start ``i``),
    which draw the fields under domain randomisation: the same call, the
    same episodes."""
    starts = np.asarray(starts, dtype=np.float64)
    if starts.ndim != 2 or starts.shape[1] != 4 or len(starts) == 0:
        raise ValueError(f"starts must be rows (x, y, v_x, v_y), shape (n, 4) with n ≥ 1, got shape {starts.shape}")
    if config is None and memory is None:
        config = own_config(policy)
    warn_unless_its_own(policy, make_config(None, memory, config), "evaluate_starts")
    seed = check_seed(seed)
    envs = UnderwaterNavVectorEnv(len(starts), disturbance=disturbance, memory=memory, config=config, dtype=dtype)
    return first_episodes(
        envs, starts, lambda observations, running: envs.step(running_actions(policy, observations, running)), seed
    )


def _file_named_in(disturbance: Any, depth: int = 0) -> str | None:
    """The first path, or string that names no field, in a suite field's
    ``disturbance``, terms of sums included (a list, or a table of kind
    ``"sum"``); ``None`` if there is none. Past ``make_config``'s depth
    limit it looks no further (``make_config`` refuses the value then)."""
    if isinstance(disturbance, os.PathLike):
        return os.fsdecode(disturbance)
    if isinstance(disturbance, str):
        return None if disturbance in NAMED_FIELDS else disturbance
    if depth >= 100:
        return None
    terms: Any
    if isinstance(disturbance, (list, tuple)):
        terms = disturbance
    elif isinstance(disturbance, dict) and disturbance.get("kind") == "sum":
        terms = disturbance.get("fields")
        if not isinstance(terms, (list, tuple)):
            return None
    else:
        return None
    for term in terms:
        found = _file_named_in(term, depth + 1)
        if found is not None:
            return found
    return None


def running_actions(policy: Callable[[np.ndarray], Any], observations: np.ndarray, running: np.ndarray) -> np.ndarray:
    """``policy``'s actions for the rows of ``observations`` that
    ``running`` marks, zero for the others (``n × 2``, float64): the Rust
    evaluation acts on its running episodes alone, so a policy that depends
    on its batch (a sampler's noise; an agent's one-row product, see
    :class:`Agent`) sees what it sees there. ``ValueError`` if the policy's
    actions are not one row of two numbers per observation (``None`` or
    non-numbers raise NumPy's ``TypeError``)."""
    actions = np.zeros((len(observations), 2))
    count = int(np.count_nonzero(running))
    if count:
        chosen = np.asarray(policy(observations[running]), dtype=np.float64)
        if chosen.shape != (count, 2):
            raise ValueError(
                f"the policy returned actions of shape {chosen.shape} for {count} observations; expected ({count}, 2)"
            )
        actions[running] = chosen
    return actions


def first_episodes(
    envs: UnderwaterNavVectorEnv,
    starts: np.ndarray,
    step: Callable[[np.ndarray, np.ndarray], tuple[Any, ...]],
    seed: int | None = None,
) -> Outcomes:
    """The :class:`Outcomes` of the episodes ``envs`` begin from ``starts``
    (one row an environment): ``step(observations, running)`` steps
    ``envs`` once (``envs.step(actions, ...)``, pushes included where
    wanted; :func:`running_actions` gives the actions of the running rows)
    and returns its result, until every environment has ended its first
    episode. ``running`` marks the environments whose first episode goes
    on; the others keep being stepped from new starts, whatever their
    actions, and are not counted. ``seed``, if given, re-seeds ``envs``
    first (``reset(seed=...)``)."""
    observations, _ = envs.reset(seed=seed, options={"starts": starts})
    lengths = np.zeros(len(starts), dtype=np.int64)
    reached = np.zeros(len(starts), dtype=bool)
    done = np.zeros(len(starts), dtype=bool)
    while not done.all():
        observations, _, terminated, truncated, _ = step(observations, ~done)
        ended = (terminated | truncated) & ~done
        lengths[ended] = envs.episode_lengths()[ended]
        reached[ended] = terminated[ended]
        done |= ended
    return Outcomes(lengths=lengths, reached=reached)


MAX_EPISODE_STEPS = 1_000_000
"""The longest episode an environment runs (the bound of
``max_episode_steps``, the Rust ``EnvConfig::validate``'s)."""


def committed_lengths(path: str | Path, actions: str = "deterministic") -> dict[str, Outcomes]:
    """Each suite field's :class:`Outcomes` from a job result of the Rust
    sweep (``results/<profile>/jobs/<job>.json``; the oracle's is
    ``oracle-suite.json``), with mean (``"deterministic"``) or sampled
    (``"stochastic"``) actions. ``ValueError`` naming the file and the field
    for a result the Rust sweep could not have written: a field listed
    twice, a key given twice, lengths that are not whole numbers of steps
    in ``1..=MAX_EPISODE_STEPS``, arrivals that are not booleans, as many
    lengths as arrivals or none at all, or an episode that stopped short of
    the time limit without reaching the goal."""
    if actions not in ("deterministic", "stochastic"):
        raise ValueError(f"actions must be 'deterministic' or 'stochastic', got {actions!r}")
    path = Path(path)
    try:
        record = json.loads(read_input(path), object_pairs_hook=_unique_keys)
        suite = record["robustness"]["suite"]
    except _KeyGivenTwice as err:
        raise ValueError(f"{path}: {err}") from err
    except RecursionError as err:
        raise ValueError(f"{path}: not a job result: its values are nested too deeply to read") from err
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: no suite record in this job result ({err!r})") from err
    if not isinstance(suite, list):
        raise ValueError(f"{path}: no suite record in this job result (`robustness.suite` is a {type(suite).__name__}, not a list)")
    if not suite:
        raise ValueError(f"{path}: `robustness.suite` is empty; a suite has at least one field")
    outcomes: dict[str, Outcomes] = {}
    for i, entry in enumerate(suite):
        name = entry.get("field") if isinstance(entry, dict) else None
        if not isinstance(name, str):
            raise ValueError(f"{path}: `robustness.suite[{i}]` names no field (`field`, a string): {_short(entry)}")
        if name in outcomes:
            raise ValueError(f"{path}: field `{name}` is listed twice in `robustness.suite`")
        outcomes[name] = _outcomes(f"{path}: field `{name}`: `{actions}`", entry.get(actions))
    return outcomes


class _KeyGivenTwice(ValueError):
    """A JSON object that gives a key twice."""


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object as a dict, refused if it gives a key twice (``json``
    would keep the last value; the Rust reader refuses a field given
    twice)."""
    table: dict[str, Any] = {}
    for key, value in pairs:
        if key in table:
            raise _KeyGivenTwice(f"key `{key}` given twice in one object")
        table[key] = value
    return table


def _short(value: Any) -> str:
    """``repr(value)``, cut short for a message."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _outcomes(where: str, record: Any) -> Outcomes:
    """One field's outcomes from its record (``{"lengths": [...],
    "reached": [...]}``), checked as the Rust sweep writes them."""
    if not isinstance(record, dict) or not {"lengths", "reached"} <= set(record):
        raise ValueError(f"{where} must hold `lengths` and `reached`, got {_short(record)}")
    lengths, reached = record["lengths"], record["reached"]
    if not isinstance(lengths, list) or not isinstance(reached, list):
        raise ValueError(f"{where}: `lengths` and `reached` must be lists, got {_short(lengths)} and {_short(reached)}")
    if not lengths or len(lengths) != len(reached):
        raise ValueError(
            f"{where} holds {len(lengths)} lengths and {len(reached)} arrivals: expected one of each per start, at least one"
        )
    for j, length in enumerate(lengths):
        # `bool` is an `int`; a float (1.7) is no number of steps.
        if type(length) is not int or not 1 <= length <= MAX_EPISODE_STEPS:
            raise ValueError(
                f"{where}: `lengths[{j}]` must be a number of steps in 1..={MAX_EPISODE_STEPS}, got {_short(length)}"
            )
    for j, arrived in enumerate(reached):
        if type(arrived) is not bool:
            raise ValueError(f"{where}: `reached[{j}]` must be true or false, got {_short(arrived)}")
    # An episode ends at the goal or at the time limit: every one that did
    # not reach the goal ran the same number of steps, the most of any.
    limits = sorted({length for length, arrived in zip(lengths, reached) if not arrived})
    if len(limits) > 1 or (limits and max(lengths) > limits[0]):
        short = limits[0]
        raise ValueError(
            f"{where} holds an episode that ended after {short} steps without reaching the goal, "
            f"beside one of {max(lengths)} steps (one that does not reach it runs the time limit)"
        )
    return Outcomes(lengths=np.asarray(lengths, dtype=np.int64), reached=np.asarray(reached, dtype=bool))


def steps_behind(outcomes: dict[str, Outcomes], reference: dict[str, Outcomes]) -> dict[str, float]:
    """Per field, how many steps longer ``outcomes``' episodes are on
    average than ``reference``'s (the oracle's: the Robustness tables'
    "behind the oracle"), for the fields both hold."""
    return {
        name: outcome.mean_length - reference[name].mean_length
        for name, outcome in outcomes.items()
        if name in reference
    }
