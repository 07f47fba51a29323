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
import warnings
from typing import Any

import numpy as np

from .vector import UnderwaterNavVectorEnv

try:
    _base_vec_env = importlib.import_module("stable_baselines3.common.vec_env.base_vec_env")
except ImportError as err:  # pragma: no cover - depends on the installation
    if err.name is not None and err.name.split(".")[0] == "stable_baselines3":
        raise ImportError(
            "underwater_nav.sb3 needs stable-baselines3 (pip install stable-baselines3); "
            "the rest of underwater_nav works without it"
        ) from err
    raise ImportError(f"underwater_nav.sb3: stable-baselines3 is installed but does not import: {err}") from err

# Read at run time, so that the package type-checks with SB3 installed or
# not: SB3's classes are `Any` to a type checker here.
VecEnv: Any = _base_vec_env.VecEnv

# What `get_attr` reads for SB3's per-environment spaces (the vector env's
# own are the batch's).
_SINGLE = {"observation_space": "single_observation_space", "action_space": "single_action_space"}


class UnderwaterNavSB3VecEnv(VecEnv):  # type: ignore[misc]
    """An SB3 ``VecEnv`` backed by :class:`UnderwaterNavVectorEnv` (the Rust
    ``BatchEnv``): rewards float32, observations float32 by default
    (``dtype``; a model saved on one env loads on another only if their
    observation dtypes agree: ``gym.make("UnderwaterNav-v0")``'s default
    is float64, ``dtype=np.float32`` there matches this one's).

    Episodes: SB3's convention is the simulator's own same-step autoreset.
    An ended environment is reset in the step that ends it; the observation
    returned for it is its next episode's first, and
    ``infos[i]["terminal_observation"]`` holds the ended one's last.
    ``infos[i]["TimeLimit.truncated"]`` is set for every environment, as
    ``DummyVecEnv`` sets it: true where a time limit ended the episode
    (bootstrap from its last observation), false elsewhere (the goal: do
    not).

    Seeding: SB3 gives environment ``i`` the seed ``seed + i``; the batch
    takes one seed, environment ``i`` drawing from its stream ``i`` of it:
    ``venv.seed(s)`` (which returns ``[s] * num_envs``) then
    ``venv.reset()`` starts environment ``i`` as ``UnderwaterNavEnv(stream=i)``
    after ``reset(seed=s)``. ``seed=`` here seeds the first reset the same
    way. Without a seed, the starts come from fresh entropy.

    ``render_mode="rgb_array"`` renders every environment
    (:meth:`get_images`), which SB3's ``render()`` tiles into one image;
    ``metadata["render_fps"]`` is the environment's (10, real time), for
    ``VecVideoRecorder``.

    The other keywords are :class:`UnderwaterNavVectorEnv`'s (``disturbance``,
    ``memory``, ``config``). One vector env holds every environment, so
    ``env_method`` and ``set_attr`` reach all of them at once, and are
    refused for a subset of ``indices``; ``get_attr`` returns the vector
    env's attribute once per index (``observation_space`` and
    ``action_space``: one environment's, as SB3's per-environment calls
    expect).
    """

    def __init__(
        self,
        num_envs: int,
        disturbance: Any = None,
        memory: Any = None,
        config: Any = None,
        render_mode: str | None = None,
        seed: int | None = None,
        dtype: Any = np.float32,
    ) -> None:
        # Before VecEnv.__init__, which asks get_attr("render_mode").
        self.vector = UnderwaterNavVectorEnv(
            num_envs, disturbance, memory, config, dtype=dtype, render_mode=render_mode
        )
        super().__init__(num_envs, self.vector.single_observation_space, self.vector.single_action_space)
        self.metadata["render_fps"] = self.vector.metadata["render_fps"]
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seeds the next reset (SB3's ``VecEnv.seed``): every environment
        with ``seed``, environment ``i`` on its stream ``i`` of it (a new
        seed from NumPy's global RNG if ``None``, as SB3 draws it)."""
        seeds: list[int | None] = super().seed(seed)
        self._seeds = [seeds[0]] * self.num_envs
        return list(self._seeds)

    def reset(self) -> np.ndarray:
        """Starts every environment: seeded if a seed was set since the last
        reset, else from each environment's own RNG. SB3's per-environment
        options are refused (the batch's one option, ``starts``, is
        :class:`UnderwaterNavVectorEnv`'s)."""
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
        # As DummyVecEnv: every environment's info tells a time limit.
        infos: list[dict[str, Any]] = [
            {"TimeLimit.truncated": bool(t and not g)} for t, g in zip(truncated, terminated)
        ]
        if info:
            final_obs = info["final_obs"]
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final_obs[i]
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Releases the simulator."""
        self.vector.close()

    def get_images(self) -> list[np.ndarray | None]:
        """Every environment's frame under ``render_mode="rgb_array"``
        (``UnderwaterNavVectorEnv.render``); without it, Nones and SB3's
        ``DummyVecEnv``'s warning."""
        if self.vector.render_mode != "rgb_array":
            warnings.warn(
                f"The render mode is {self.vector.render_mode}, but this method assumes it is `rgb_array` to obtain images."
            )
            return [None] * self.num_envs
        frames = self.vector.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def _indices(self, indices: Any) -> list[int]:
        """SB3's ``indices`` as a list, each checked to be an environment."""
        chosen = [int(i) for i in self._get_indices(indices)]
        for i in chosen:
            if not 0 <= i < self.num_envs:
                raise IndexError(f"UnderwaterNavSB3VecEnv: environment {i} is not among the {self.num_envs}")
        return chosen

    def _all(self, indices: Any, what: str) -> list[int]:
        """``indices``, refused unless they are every environment."""
        chosen = self._indices(indices)
        if sorted(chosen) != list(range(self.num_envs)):
            raise ValueError(
                f"UnderwaterNavSB3VecEnv.{what} reaches every environment at once (one batch holds them "
                f"all), not environments {chosen} alone: leave indices out"
            )
        return chosen

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute, once per index (``observation_space``
        and ``action_space``: one environment's)."""
        value = getattr(self.vector, _SINGLE.get(attr_name, attr_name))
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Sets the vector env's attribute, for every environment (refused
        for some of them; ``render_mode`` is fixed when the env is made)."""
        self._all(indices, "set_attr")
        if attr_name == "render_mode":
            raise ValueError("UnderwaterNavSB3VecEnv.set_attr: render_mode is fixed when the env is made")
        setattr(self.vector, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list[Any]:
        """Calls the vector env's method once, for every environment (refused
        for some of them): its result, once per environment."""
        chosen = self._all(indices, "env_method")
        result = getattr(self.vector, method_name)(*method_args, **method_kwargs)
        return [result for _ in chosen]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No environment is wrapped."""
        return [False for _ in self._indices(indices)]
