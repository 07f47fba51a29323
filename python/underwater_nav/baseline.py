"""The paper's baseline policy, accelerate straight towards the goal, and the
compensating and intercepting controllers, which steer by the disturbance
estimate."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from .envs import real


def baseline_action(observation: ArrayLike) -> tuple[float, float]:
    """The baseline's action ``(cos θ, sin θ)``, ``θ = atan2(-y, -x)``, from
    an observation whose first two values are the position.

    Computed through the angle, as the authors do, by the Rust
    ``dynamics::baseline_action``: bit for bit the action of the Rust
    baseline (``experiments::Baseline``). Its trigonometry is the crate's
    own, within 1 ulp of the C library's in θ, ``cos θ`` and ``sin θ``.
    """
    x, y = _observation(observation, "baseline_action", 2)
    return _core.baseline_action(x, y)


def baseline_actions(observations: ArrayLike) -> np.ndarray:
    """The baseline's actions for a batch of observations (``n × obs_dim``),
    ``n × 2`` float64: :func:`baseline_action` of every row, bit for bit, in
    one call."""
    return _core.baseline_actions(np.asarray(observations))


def compensator_action(observation: ArrayLike, friction: float = 0.5) -> tuple[float, float]:
    """The compensating controller's unit heading from an observation that
    holds the last step's disturbance estimate right after the state
    (``memory="estimate"`` or ``{"estimates": k}``): it treats the estimate
    as a uniform field and steers towards the fastest velocity at the goal
    that the thrust can hold against it, but no slower than half the
    still-water speed (``1 / (2 friction)``), so that it advances across a
    current as strong as the thrust. ``friction`` is the config's
    ``k_f``. Bit for bit the Rust ``dynamics::compensator_heading``, what
    ``prior="compensator"`` adds to the action."""
    return _core.compensator_action(_observation(observation, "compensator_action", 6), real(friction, "friction"))


def intercept_action(
    observation: ArrayLike,
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: int = 101,
) -> tuple[float, float]:
    """The intercepting controller's unit heading from an observation that
    holds the last step's disturbance estimate right after the state
    (``memory="estimate"`` or ``{"estimates": k}``): it treats the estimate
    as a uniform field, finds the earliest step at which a constant heading
    brings the vehicle within ``goal_radius`` of the goal (planning twice
    ``max_episode_steps`` ahead) and heads that way; called every step, it
    replans every step. The defaults are the paper's vehicle and goal. Bit
    for bit the Rust ``dynamics::intercept_heading``, what
    ``prior="intercept"`` adds to the action."""
    return _plan(_core.intercept_action, _observation(observation, "intercept_action", 6), friction, dt, goal_radius, max_episode_steps)


def intercept_path_action(
    observation: ArrayLike,
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: int = 101,
) -> tuple[float, float]:
    """The intercepting controller along the path: its unit heading from an
    observation that holds three steps of history or more right after the
    state (``memory={"history": k}``, ``k >= 3``). From them it measures the
    last three steps' disturbances and where they were felt, fits the
    field's change along the path where the last two steps changed at the
    same rate (a field does, a push that changes every step does not), plans
    as :func:`intercept_action` does, and replans once under the mean of the
    fitted field along that plan. Without a fit it is
    :func:`intercept_action` on the newest measurement. The defaults are
    the paper's vehicle and goal. Bit for bit the Rust
    ``dynamics::intercept_heading_along_path``, what
    ``prior="intercept_path"`` adds to the action."""
    return _plan(_core.intercept_path_action, _observation(observation, "intercept_path_action", 22), friction, dt, goal_radius, max_episode_steps)



def intercept_swirl_action(
    observation: ArrayLike,
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: int = 101,
) -> tuple[float, float]:
    """The intercepting controller that identifies swirls, from the same
    observation as :func:`intercept_path_action`: where one swirl reproduces
    the last three measured disturbances (the normals to two of them cross
    at its centre), the earliest constant heading flown under it that a
    refined search finds (8 headings from the one at the goal, the best
    refined 3 times); elsewhere :func:`intercept_path_action`. Bit for bit
    the Rust ``dynamics::intercept_heading_identified`` (method
    ``intercept_swirl``), which ``prior="intercept_swirl"`` adds to the
    action."""
    return _plan(_core.intercept_swirl_action, _observation(observation, "intercept_swirl_action", 22), friction, dt, goal_radius, max_episode_steps)


def intercept_swirl_turning_action(
    observation: ArrayLike,
    friction: float = 0.5,
    dt: float = 0.1,
    goal_radius: float = 1.0,
    max_episode_steps: int = 101,
) -> tuple[float, float]:
    """:func:`intercept_swirl_action` with plans that turn as well: under an
    identified swirl the same refined search is also flown steering at a
    constant angle to the goal's bearing, kept where it arrives sooner than
    any constant heading (or, neither arriving, comes nearer). Bit for bit
    the Rust ``dynamics::intercept_heading_identified_turning`` (method
    ``intercept_swirl_turning``), which ``prior="intercept_swirl_turning"``
    adds to the action."""
    return _plan(_core.intercept_swirl_turning_action, _observation(observation, "intercept_swirl_turning_action", 22), friction, dt, goal_radius, max_episode_steps)


def _plan(
    controller: Callable[[list[float], float, float, float, Any], tuple[float, float]],
    values: list[float],
    friction: Any,
    dt: Any,
    goal_radius: Any,
    max_episode_steps: Any,
) -> tuple[float, float]:
    """Calls a planning controller of the Rust core with its arguments as the
    types it takes; it checks the vehicle and goal as an environment's config
    is checked (``ValueError`` naming the parameter), ``max_episode_steps``
    an integer."""
    return controller(values, real(friction, "friction"), real(dt, "dt"), real(goal_radius, "goal_radius"), max_episode_steps)


def _observation(observation: ArrayLike, function: str, count: int) -> list[float]:
    """The first ``count`` values (at most) of one observation, as floats;
    ``ValueError`` naming ``function`` for anything but one observation of
    real numbers (a batch, complex or text values), or one of fewer than
    two values (a position). Its length beyond that is the Rust side's to
    check, with the memory it needs."""
    values = np.asarray(observation)
    real = np.issubdtype(values.dtype, np.floating) or np.issubdtype(values.dtype, np.integer)
    if values.ndim != 1 or not real or len(values) < 2:
        raise ValueError(
            f"{function}: expected one observation, a 1-D array of at least 2 real numbers (the position first), "
            f"got shape {values.shape} of dtype {values.dtype}"
        )
    return [float(v) for v in values[:count]]
