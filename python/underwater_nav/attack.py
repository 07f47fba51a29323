"""The attacker's side of the robustness measurement as a Gymnasium
environment: train your own attacker (with SB3 or anything else) against
any vehicle policy, ours or yours.

>>> import underwater_nav
>>> env = underwater_nav.AttackerEnv(underwater_nav.baseline_action)
>>> observation, info = env.reset(seed=0)
>>> observation, reward, terminated, truncated, info = env.step([0.0])  # straight away from the goal
>>> reward
1.0
"""

from __future__ import annotations

from typing import Any, Callable, NoReturn

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core
from .adversary import NATURE_BUDGET, angle_push
from .agent import own_config, warn_unless_its_own
from .envs import UnderwaterNavEnv, check_seed, real, refuse_copy, refuse_render_mode
from .render import RENDER_FPS


MAX_BUDGET = _core.MAX_BUDGET
"""The longest push an attacker may be given (`cargo xtask attack
--budget`'s bound, and every push function's): ten times the vehicle's
thrust."""


class AttackerEnv(gym.Env):
    """An attacker against a vehicle that follows ``vehicle_policy`` (an
    observation to two numbers, e.g. ``underwater_nav.baseline_action``),
    as the Rust attack (``experiments::attack``) trains its own.

    - Observation: the vehicle's (the same layout and memory).
    - Action: ``Box(-1, 1, (1,))``, an angle in half-turns from the
      direction straight away from the goal (``angle = π · action[0]``,
      normalised as Gymnasium advises); the push is ``budget · R(angle) ·
      p̂`` of length ``budget`` (:func:`underwater_nav.angle_push`): 0 is
      the analytic attacker, ±1 pushes straight towards the goal.
    - Reward: +1 for every step the vehicle takes (the vehicle's -1: the
      game is zero-sum); the episode is the vehicle's.

    The push is added to the field: in still water (no ``disturbance``,
    the default, or ``"zero"``: where the Rust attack scores every agent)
    it is the whole disturbance. ``memory`` and ``config`` are the vehicle's environment's,
    as :class:`UnderwaterNavEnv` takes them; for a trained :class:`Agent`
    given neither, its own ``env_config``, prior included, under
    ``disturbance`` (``AttackerEnv(agent)`` is ``AttackerEnv(agent,
    config=agent.config("zero"))``: the agent in its own environment in
    still water, whatever field it was trained on, as the Rust attack
    scores it), as ``Suite.evaluate`` does."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}
    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(
        self,
        vehicle_policy: Callable[[np.ndarray], Any],
        disturbance: Any = None,
        memory: Any = None,
        config: dict[str, Any] | _core.EnvConfig | None = None,
        budget: float = NATURE_BUDGET,
        stream: int = 0,
        render_mode: str | None = None,
    ) -> None:
        refuse_render_mode(render_mode, ("rgb_array",))
        if not callable(vehicle_policy):
            raise ValueError(f"vehicle_policy must be callable (observation -> action), got {vehicle_policy!r}")
        budget = real(budget, "budget")
        if not (np.isfinite(budget) and 0.0 <= budget <= MAX_BUDGET):
            raise ValueError(f"budget {budget} must be in [0, {MAX_BUDGET}] (the thrust is 1), as `cargo xtask attack` takes it")
        own = own_config(vehicle_policy)
        if config is None and memory is None and own is not None:
            # An agent's, or its sampler's agent's, own environment; not
            # `env_config` itself, which holds the field it was trained on.
            config = own.under("zero" if disturbance is None else disturbance)
            disturbance = None
        self.vehicle = UnderwaterNavEnv(disturbance, memory, config, stream=stream, render_mode=render_mode)
        warn_unless_its_own(vehicle_policy, self.vehicle.config, "AttackerEnv")
        self.render_mode = render_mode
        self.vehicle_policy = vehicle_policy
        self.budget = budget
        self.observation_space = self.vehicle.observation_space
        self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
        self._observation: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts the vehicle's episode (``options={"start": (x, y, v_x,
        v_y)}`` as ``UnderwaterNavEnv.reset``; a refused one changes
        nothing)."""
        if seed is not None:
            seed = check_seed(seed)
        self._observation, info = self.vehicle.reset(seed=seed, options=options)
        super().reset(seed=seed)
        return self._observation, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """The vehicle acts on its observation, pushed at ``π · action[0]``
        radians from the direction away from the goal."""
        if self._observation is None:
            raise RuntimeError("AttackerEnv.step: call reset first")
        values = np.asarray(action, dtype=np.float64)
        if values.size != 1:
            raise ValueError(f"AttackerEnv.step: the action is one number (shape (1,)), got shape {values.shape}")
        angle = np.pi * float(values.reshape(-1)[0])
        if not np.isfinite(angle):
            raise ValueError(
                f"AttackerEnv.step: the action must be a finite number (π times it is the push's angle), "
                f"got {values.reshape(-1)[0]!r}"
            )
        observation = self._observation
        push = angle_push(angle, observation[0], observation[1], self.budget)
        vehicle_action = self.vehicle_policy(observation)
        # Added to the field: in still water, 0 + push is the push itself,
        # bit for bit the Rust attack's disturbance.
        self._observation, _, terminated, truncated, info = self.vehicle.step(vehicle_action, push=push)
        return self._observation, 1.0, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The vehicle's frame (:meth:`UnderwaterNavEnv.render`): its path
        under the attack so far, over its environment's own field."""
        return self.vehicle.render()

    def close(self) -> None:
        """Closes the vehicle's environment (its simulator released): any
        later use raises ``RuntimeError``."""
        self.vehicle.close()
        super().close()

    def __copy__(self) -> NoReturn:
        """Refused (:func:`underwater_nav.envs.refuse_copy`): its vehicle's
        simulator lives in Rust."""
        refuse_copy(self)
