"""An adversary's pushes: the two ways the Rust trainers turn a player's
action into a disturbance, for the ``push=`` and ``disturbance=`` keywords
of ``UnderwaterNavEnv.step`` (``pushes=``, ``disturbances=`` of the vector
env's).

>>> import numpy as np
>>> import underwater_nav
>>> env = underwater_nav.UnderwaterNavEnv(disturbance="swirl")
>>> observation, _ = env.reset(seed=0)
>>> push = underwater_nav.nature_push((3.0, -1.0))  # the paper's nature, length 0.5
>>> observation, reward, terminated, truncated, info = env.step((0.0, 1.0), push=push)
>>> round(float(np.hypot(*push)), 12)
0.5
"""

from __future__ import annotations

import numpy as np

from . import _core

NATURE_BUDGET = 0.5
"""The length of the paper's nature's push (``dynamics::NATURE_LIMIT``)."""


def nature_push(action, budget: float = NATURE_BUDGET) -> tuple[float, float]:
    """The paper's nature: the raw action ``(a_x, a_y)`` clipped to
    ``[-budget, budget]`` per component, then scaled to length ``budget``
    (the zero action pushes along +x). Bit for bit the Rust
    ``dynamics::unit_heading``, as the paper's robust training turns
    nature's action into its disturbance (there the push takes the field's
    place: ``step(action, disturbance=nature_push(a))``)."""
    return _core.nature_push(np.asarray(action, dtype=np.float64).ravel(), float(budget))


def nature_pushes(actions, budget: float = NATURE_BUDGET) -> np.ndarray:
    """:func:`nature_push` of every row of ``actions`` (``n × 2``), ``n × 2``
    float64, in one call."""
    return _core.nature_pushes(np.asarray(actions, dtype=np.float64), float(budget))


def angle_push(angle: float, x: float, y: float, budget: float = NATURE_BUDGET) -> tuple[float, float]:
    """The push of a player heading ``angle`` radians counter-clockwise from
    the direction straight away from the goal, of length ``budget``, at
    position ``(x, y)`` (along +x at the goal itself): angle 0 pushes the
    vehicle straight away. Bit for bit the Rust ``dynamics::angle_push``,
    the parametrisation of the worst-case attacker and of the angle nature
    (both add it to the field: ``step(action, push=angle_push(...))``)."""
    return _core.angle_push(float(angle), float(x), float(y), float(budget))


def angle_pushes(angles, observations, budget: float = NATURE_BUDGET) -> np.ndarray:
    """:func:`angle_push` for a batch: ``angles[i]`` at the position that
    begins row ``i`` of ``observations`` (``n × obs_dim``), ``n × 2`` float64,
    in one call."""
    return _core.angle_pushes(
        np.asarray(angles, dtype=np.float64).ravel(), np.asarray(observations, dtype=np.float64), float(budget)
    )
