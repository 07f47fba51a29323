"""The paper's baseline policy: accelerate straight towards the goal."""

from __future__ import annotations

import math

import numpy as np


def baseline_action(observation) -> tuple[float, float]:
    """The baseline's action ``(cos θ, sin θ)``, ``θ = atan2(-y, -x)``, from
    an observation whose first two values are the position.

    Computed through the angle with the C library's ``atan2``, ``cos`` and
    ``sin`` (Python's ``math``), as the Rust ``experiments::Baseline`` and
    the authors' code do: bit for bit the Rust baseline's action.
    """
    theta = math.atan2(-float(observation[1]), -float(observation[0]))
    return math.cos(theta), math.sin(theta)


def baseline_actions(observations: np.ndarray) -> np.ndarray:
    """The baseline's actions for a batch of observations (``n × obs_dim``),
    ``n × 2``, with NumPy's vectorised ``arctan2``/``cos``/``sin``, which may
    differ from the C library's in the last bit."""
    theta = np.arctan2(-observations[:, 1], -observations[:, 0])
    return np.stack([np.cos(theta), np.sin(theta)], axis=1)
