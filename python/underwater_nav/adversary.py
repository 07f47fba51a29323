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

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from .envs import real
from .vector import check_num_envs

NATURE_BUDGET = 0.5
"""The length of the paper's nature's push (``dynamics::NATURE_LIMIT``)."""


def nature_push(action: ArrayLike, budget: float = NATURE_BUDGET) -> tuple[float, float]:
    """The paper's nature: the raw action ``(a_x, a_y)`` clipped to
    ``[-budget, budget]`` per component, then scaled to length ``budget``
    (the zero action pushes along +x). Bit for bit the Rust
    ``dynamics::unit_heading``, as the paper's robust training turns
    nature's action into its disturbance (there the push takes the field's
    place: ``step(action, disturbance=nature_push(a))``)."""
    return _core.nature_push(np.asarray(action, dtype=np.float64), real(budget, "budget"))


def nature_pushes(actions: ArrayLike, budget: float = NATURE_BUDGET) -> np.ndarray:
    """:func:`nature_push` of every row of ``actions`` (``n × 2``), ``n × 2``
    float64, in one call."""
    return _core.nature_pushes(np.asarray(actions, dtype=np.float64), real(budget, "budget"))


def angle_push(angle: float, x: float, y: float, budget: float = NATURE_BUDGET) -> tuple[float, float]:
    """The push of a player heading ``angle`` radians counter-clockwise from
    the direction straight away from the goal, of length ``budget``, at
    position ``(x, y)`` (along +x at the goal itself): angle 0 pushes the
    vehicle straight away. Bit for bit the Rust ``dynamics::angle_push``,
    the parametrisation of the worst-case attacker and of the angle nature
    (both add it to the field: ``step(action, push=angle_push(...))``)."""
    return _core.angle_push(real(angle, "angle"), real(x, "x"), real(y, "y"), real(budget, "budget"))


def angle_pushes(angles: ArrayLike, observations: ArrayLike, budget: float = NATURE_BUDGET) -> np.ndarray:
    """:func:`angle_push` for a batch: ``angles[i]`` (``(n,)``, or ``(n,
    1)``: a batch of one-number actions) at the position that begins row
    ``i`` of ``observations`` (``n × obs_dim``), ``n × 2`` float64, in one
    call."""
    return _core.angle_pushes(
        np.asarray(angles, dtype=np.float64), np.asarray(observations, dtype=np.float64), real(budget, "budget")
    )


class PersistentPushes:
    """Nature's slowly changing push for a batch of environments, as the
    Rust trainers apply ``[nature] persistence`` ρ: ``d_n = ρ d_{n−1} +
    (1 − ρ) push_n``, from each episode's first push (``rarl::persistent_push``,
    bit for bit). Call it once a step, before the step, with the step's
    pushes and the vector env's ``steps()`` (0 at an episode's first step);
    it returns the disturbances to step with and keeps them as the next
    step's ``d_{n−1}``:

    >>> import numpy as np, underwater_nav
    >>> envs = underwater_nav.UnderwaterNavVectorEnv(2, "zero")
    >>> observations, _ = envs.reset(seed=0)
    >>> persist = underwater_nav.PersistentPushes(0.9, 2)
    >>> pushes = underwater_nav.angle_pushes(np.zeros(2), observations)
    >>> disturbances = persist(pushes, envs.steps())
    >>> bool(np.array_equal(disturbances, pushes))   # an episode's first step: the push itself
    True
    >>> observations, *_ = envs.step(np.zeros((2, 2)), disturbances=disturbances)
    """

    def __init__(self, persistence: float, num_envs: int) -> None:
        persistence = real(persistence, "persistence")
        if not 0.0 <= persistence < 1.0:
            raise ValueError(f"persistence must be in [0, 1), got {persistence}")
        check_num_envs(num_envs)
        self.persistence = persistence
        self.last = np.zeros((int(num_envs), 2))

    def __call__(self, pushes: Any, steps: Any) -> np.ndarray:
        """The step's disturbances (``num_envs × 2``) from its ``pushes``
        (``num_envs × 2``) and each environment's ``steps`` so far
        (non-negative integers, ``(num_envs,)``)."""
        steps = np.asarray(steps)
        if steps.ndim != 1 or steps.dtype.kind not in "iu" or np.any(steps < 0):
            raise ValueError(
                "steps must be each environment's steps so far (envs.steps()), non-negative integers "
                f"of shape (num_envs,) = ({len(self.last)},), got {steps!r}"
            )
        first = steps == 0
        disturbances = _core.persistent_pushes(
            self.last, np.asarray(pushes, dtype=np.float64), first, self.persistence
        )
        self.last = disturbances
        return disturbances
