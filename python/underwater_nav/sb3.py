"""Stable-Baselines3's ``VecEnv`` over the Rust batch: every environment
stepped in one call, for SB3's algorithms.

Needs ``stable-baselines3`` (and so torch), which the package does not
install; importing this module without it raises ``ImportError`` saying so.

>>> from stable_baselines3 import PPO
>>> from stable_baselines3.common.vec_env import VecMonitor
>>> from underwater_nav.sb3 import UnderwaterNavSB3VecEnv
>>> venv = VecMonitor(UnderwaterNavSB3VecEnv(16, disturbance="swirl", seed=0))
>>> model = PPO("MlpPolicy", venv, n_steps=256, batch_size=256).learn(300_000)
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from .vector import UnderwaterNavVectorEnv

try:
    _base_vec_env = importlib.import_module("stable_baselines3.common.vec_env.base_vec_env")
except ImportError as err:  # pragma: no cover - depends on the installation
    raise ImportError(
        "underwater_nav.sb3 needs stable-baselines3 (pip install stable-baselines3); "
        "the rest of underwater_nav works without it"
    ) from err

# Read at run time, so that the package type-checks with SB3 installed or
# not: SB3's classes are `Any` to a type checker here.
VecEnv: Any = _base_vec_env.VecEnv



class UnderwaterNavSB3VecEnv(VecEnv):  # type: ignore[misc]
    """An SB3 ``VecEnv`` backed by :class:`UnderwaterNavVectorEnv` (the Rust
    ``BatchEnv``), float32 observations and rewards.

    Episodes: SB3's convention is the simulator's own same-step autoreset.
    An ended environment is reset in the step that ends it; the observation
    returned for it is its next episode's first, and
    ``infos[i]["terminal_observation"]`` holds the ended one's last, with
    ``infos[i]["TimeLimit.truncated"]`` telling a time limit (bootstrap
    from it) from the goal (do not).

    Seeding: SB3 gives environment ``i`` the seed ``seed + i``; the batch
    takes one seed, environment ``i`` drawing from its stream ``i`` of it,
    so the first environment's seed seeds the batch: ``venv.seed(s)`` then
    ``venv.reset()`` starts environment ``i`` as ``UnderwaterNavEnv(stream=i)``
    after ``reset(seed=s)``. ``seed=`` here seeds the first reset the same
    way. Without a seed, the starts come from fresh entropy.

    ``render_mode="rgb_array"`` renders every environment
    (:meth:`get_images`), which SB3's ``render()`` tiles into one image.

    The other keywords are :class:`UnderwaterNavVectorEnv`'s (``disturbance``,
    ``memory``, ``config``); ``env_method``, ``get_attr`` and ``set_attr``
    reach the one vector env that holds every environment, so an attribute
    set is set for all of them.
    """

    def __init__(
        self,
        num_envs: int,
        disturbance: Any = None,
        memory: Any = None,
        config: Any = None,
        render_mode: str | None = None,
        seed: int | None = None,
    ) -> None:
        # Before VecEnv.__init__, which asks get_attr("render_mode").
        self.vector = UnderwaterNavVectorEnv(
            num_envs, disturbance, memory, config, dtype=np.float32, render_mode=render_mode
        )
        super().__init__(num_envs, self.vector.single_observation_space, self.vector.single_action_space)
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        """Starts every environment: seeded by the first of SB3's seeds if
        one was set since the last reset, else from each environment's own
        RNG. SB3's per-environment options are refused (the batch's one
        option, ``starts``, is :class:`UnderwaterNavVectorEnv`'s)."""
        if any(self._options):
            raise ValueError(
                f"UnderwaterNavSB3VecEnv.reset: options are not supported, got {self._options!r}; "
                "start environments from given states with venv.vector.reset(options={'starts': ...})"
            )
        observations, _ = self.vector.reset(seed=self._seeds[0])
        self._reset_seeds()
        self._reset_options()
        return observations

    def step_async(self, actions: np.ndarray) -> None:
        """Keeps the actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One step of every environment (SB3's ``step`` calls it)."""
        if self._actions is None:
            raise RuntimeError("UnderwaterNavSB3VecEnv.step_wait: call step_async first")
        actions, self._actions = self._actions, None
        observations, rewards, terminated, truncated, info = self.vector.step(actions)
        dones = terminated | truncated
        # SB3 wants one dict per environment; only the ended ones carry data.
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if info:
            final_obs = info["final_obs"]
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final_obs[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i])
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Releases the simulator."""
        self.vector.close()

    def get_images(self) -> list[np.ndarray | None]:
        """Every environment's frame under ``render_mode="rgb_array"``
        (``UnderwaterNavVectorEnv.render``); Nones without a render mode."""
        if self.vector.render_mode is None:
            return [None] * self.num_envs
        frames = self.vector.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute, once per index."""
        return [getattr(self.vector, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Sets the vector env's attribute (for every environment: one batch
        holds them all)."""
        setattr(self.vector, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """Calls the vector env's method, once per index."""
        method = getattr(self.vector, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No environment is wrapped."""
        return [False for _ in self._get_indices(indices)]
