"""The paper's baseline policy: accelerate straight towards the goal."""

from __future__ import annotations

import numpy as np

from . import _core


def baseline_action(observation) -> tuple[float, float]:
    """The baseline's action ``(cos θ, sin θ)``, ``θ = atan2(-y, -x)``, from
    an observation whose first two values are the position.

    Computed through the angle, as the authors do, by the Rust
    ``dynamics::baseline_action``: bit for bit the action of the Rust
    baseline (``experiments::Baseline``). Its trigonometry is the crate's
    own, within 1 ulp of the C library's in θ, ``cos θ`` and ``sin θ``.
    """
    return _core.baseline_action(float(observation[0]), float(observation[1]))


def baseline_actions(observations: np.ndarray) -> np.ndarray:
    """The baseline's actions for a batch of observations (``n × obs_dim``),
    ``n × 2`` float64: :func:`baseline_action` of every row, bit for bit, in
    one call."""
    return _core.baseline_actions(np.asarray(observations))
