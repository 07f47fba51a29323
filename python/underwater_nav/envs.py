"""The single environment: ``gymnasium.Env`` around the Rust ``NavEnv``."""

from __future__ import annotations

from typing import Any, NoReturn, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core
from .render import RENDER_FPS, Frames, view_half_width


def make_config(
    disturbance: Any = None, memory: Any = None, config: dict[str, Any] | _core.EnvConfig | None = None
) -> _core.EnvConfig:
    """Builds and validates an environment config on the Rust side.

    ``disturbance``: a paper field's name (``"swirl"``, ``"current_v"``,
    ``"current_h"``, ``"constant"``, ``"zero"``), the path of a TOML file
    describing a field (``str`` or ``os.PathLike``), a dict such as
    ``{"kind": "swirl", "b": 0.5, "x0": 5.0, "y0": 1.0}``, or a list of
    those (their sum). ``None`` is the Rust default, no field.

    ``memory``: ``False``/``"none"`` (4 values), ``True``/``"state"`` (the
    paper's ``[s_n, s_{n-1}]``, 8), ``"estimate"`` (``[s_n, d̂_{n-1}]``, 6),
    ``"state_action"`` (10), ``{"history": k}`` (``4 + 6k``, 1 ≤ k ≤ 8) or
    ``{"estimates": k}`` (``4 + 2k``, 1 ≤ k ≤ 8).

    ``config``: the other keys of the Rust ``EnvConfig`` (``dt``,
    ``friction``, ``goal_radius``, ``max_episode_steps``,
    ``start_position_bound``, ``start_velocity_bound``,
    ``randomized_disturbance``, ``probes``, and a prior's ``prior``,
    ``residual_scale``, ``clip_residual``, ``observe_memory``,
    ``replan_every``, ``replan_on_misfit``), as in its TOML form.

    ``config`` may also be an :class:`EnvConfig` (an agent's
    ``env_config``, say): it is used as it is, or with ``disturbance``
    under that field instead (``EnvConfig.under``); its memory is its own.

    Raises :class:`underwater_nav.DisturbanceError` or
    :class:`underwater_nav.ConfigError` (both ``ValueError``) with the Rust
    error's message, or ``TypeError`` for a value TOML cannot hold.
    """
    if isinstance(config, _core.EnvConfig):
        if memory is not None:
            raise TypeError("an EnvConfig holds its memory: pass memory only with a dict config")
        return config if disturbance is None else config.under(disturbance)
    if config is not None and not isinstance(config, dict):
        raise TypeError(
            f"config must be a dict of the EnvConfig's keys (or an EnvConfig), got a {type(config).__name__}"
        )
    return _core.EnvConfig(disturbance=disturbance, memory=memory, config=config)


def time_limited_config(
    disturbance: Any, memory: Any, config: dict[str, Any] | _core.EnvConfig | None, max_episode_steps: Any
) -> _core.EnvConfig:
    """:func:`make_config`, with ``max_episode_steps`` (if not ``None``) as
    the simulator's own time limit, the config key of that name: what
    Gymnasium's ``max_episode_steps`` means (``gym.make_vec`` hands it to
    the vector env). ``ValueError`` where ``config`` says otherwise."""
    if max_episode_steps is None:
        return make_config(disturbance, memory, config)
    if (
        isinstance(max_episode_steps, (bool, np.bool_))
        or not isinstance(max_episode_steps, (int, np.integer))
        or max_episode_steps < 1
    ):
        raise ValueError(f"max_episode_steps must be a positive integer, got {max_episode_steps!r}")
    limit = int(max_episode_steps)
    if isinstance(config, _core.EnvConfig):
        built = make_config(disturbance, memory, config)
        if built.max_episode_steps != limit:
            raise ValueError(
                f"max_episode_steps={limit}, but the EnvConfig given has max_episode_steps = "
                f"{built.max_episode_steps}: give one of the two"
            )
        return built
    merged = dict(config or {})
    if merged.get("max_episode_steps", limit) != limit:
        raise ValueError(
            f"max_episode_steps={limit}, but config has max_episode_steps = "
            f"{merged['max_episode_steps']!r}: give one of the two"
        )
    merged["max_episode_steps"] = limit
    return make_config(disturbance, memory, merged)


def refuse_render_mode(render_mode: Any, supported: tuple[str, ...] = ()) -> None:
    """Raises ``TypeError`` for a ``render_mode`` other than ``None`` and
    those ``supported``. A ``TypeError``, as for an argument the constructor
    does not take, so that SB3's ``make_vec_env`` and ``PPO("MlpPolicy",
    env_id)``, which ask for ``"rgb_array"`` and make the environment again
    without it on a ``TypeError``, make the vector env, which does not
    render."""
    if render_mode is not None and render_mode not in supported:
        what = f"renders {', '.join(map(repr, supported))} only" if supported else "does not render"
        raise TypeError(f"render_mode {render_mode!r} is not supported (the environment {what})")


class Closed:
    """Stands for a closed environment's simulator: ``close()`` releases the
    Rust memory (a vector env of a million environments holds gigabytes),
    and any later use raises ``RuntimeError`` naming the environment,
    rather than step a simulator the user has let go."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attribute: str) -> NoReturn:
        raise closed_error(self._name)


def closed_error(name: str) -> RuntimeError:
    """What a closed environment's every use raises (:class:`Closed`)."""
    return RuntimeError(f"{name} is closed (close() released its simulator): make another")


def refuse_copy(env: Any) -> NoReturn:
    """Raises ``TypeError`` for a copy of ``env``: its simulator lives in
    Rust, and a shallow copy would share it (stepping one would step both),
    as a deep copy or a pickle cannot be made of it at all."""
    raise TypeError(
        f"{type(env).__name__} cannot be copied (its simulator lives in Rust, and a copy would share it): "
        "make another from the same arguments, e.g. gym.make(env.spec)"
    )


def observation_space(config: _core.EnvConfig, dtype: Any) -> spaces.Box:
    """The observation space of one environment: unbounded (the simulator
    never clips the state), ``config.obs_dim`` values."""
    return spaces.Box(-np.inf, np.inf, shape=(config.obs_dim,), dtype=dtype)


def action_space() -> spaces.Box:
    """The action space: two numbers in ``[-1, 1]``, a heading (the simulator
    clips each component to ``[-1, 1]`` and scales the vector to length 1;
    the zero vector heads along +x)."""
    return spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


def entropy_seed() -> int:
    """A 64-bit seed from the OS, for an environment never given one (as
    Gymnasium's own unseeded environments are)."""
    return int(np.random.SeedSequence().generate_state(1, dtype=np.uint64)[0])


def real(value: Any, name: str) -> float:
    """``value`` as a float, or ``TypeError`` naming the argument ``name``
    for what is no real number (``None``, a string, a complex number)."""
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    return float(value)


def check_seed(seed: Any, what: str = "seed") -> int:
    """``seed`` as a ``u64``, or ``ValueError`` naming it as ``what``."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{what} must be a non-negative integer, got {seed!r}")
    value = int(seed)
    if not 0 <= value < 2**64:
        raise ValueError(f"{what} must be in [0, 2**64), got {value}")
    return value


class UnderwaterNavEnv(gym.Env):
    """The navigation task of Parras & Zazo (ICASSP 2021), stepped by the
    Rust ``dynamics::NavEnv``.

    - Observation: ``[x, y, v_x, v_y]`` followed by the memory's values
      (see ``README.md``), ``float64`` by default (the simulator's own
      numbers; ``dtype=np.float32`` rounds them).
    - Action: ``Box(-1, 1, (2,))``, a heading.
    - Reward: -1 every step, the arriving one included.
    - ``terminated``: within ``goal_radius`` (1 m) of the origin after the
      step; ``truncated``: the time limit (101 steps) without arriving.
      Never both.
    - ``reset(seed=s)`` re-seeds the Rust RNG (``env_rng(s, stream)``), so
      starts are reproducible and environment ``stream`` of a vector env
      seeded with ``s`` replays exactly; ``reset(options={"start": (x, y,
      v_x, v_y)})`` starts there.

    The Rust RNG, not ``self.np_random``, draws every start: ``np_random``
    is seeded as Gymnasium requires but unused.

    ``render_mode="rgb_array"``: :meth:`render` returns the frame of the
    episode so far (the field's arrows, the goal, the path, the vehicle;
    :mod:`underwater_nav.render`), for ``RecordVideo`` and the like.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}
    # Boxes, not Gymnasium's `Space[Any]`: `.shape[0]`, `.low` type-check.
    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(
        self,
        disturbance: Any = None,
        memory: Any = None,
        config: dict[str, Any] | _core.EnvConfig | None = None,
        dtype: Any = np.float64,
        stream: int = 0,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        refuse_render_mode(render_mode, ("rgb_array",))
        self.config = time_limited_config(disturbance, memory, config, max_episode_steps)
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype}")
        self.stream = check_seed(stream)
        self.render_mode = render_mode
        self._frames = (
            Frames(view_half_width(self.config), self.config.goal_radius)
            if render_mode == "rgb_array"
            else None
        )
        self.observation_space = observation_space(self.config, self.dtype)
        self.action_space = action_space()
        self._env = _core.NavEnv(
            self.config, entropy_seed(), stream=self.stream, float32=self.dtype == np.float32
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode: from ``options["start"]`` if given, else drawn
        from the Rust RNG, re-seeded first when ``seed`` is given. A
        refused seed, option or start (``ValueError``) changes nothing."""
        if seed is not None:
            # Before Gymnasium's reset, which takes a Python int alone.
            seed = check_seed(seed)
        options = options or {}
        unknown = set(options) - {"start"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: the only option is 'start'")
        if "start" in options:
            start = np.asarray(options["start"], dtype=np.float64)
            if start.shape != (4,):
                raise ValueError(f"options['start'] must be (x, y, v_x, v_y), got shape {start.shape}")
            # The Rust side checks the start, then re-seeds for the episodes
            # after this one (and, under domain randomisation, this one's
            # field), then starts here.
            observation = self._env.reset_to(tuple(start.tolist()), seed)
        else:
            observation = self._env.reset(seed)
        super().reset(seed=seed)
        if self._frames is not None:
            x, y, _, _ = self._env.state
            self._frames.start(self._env.disturbance_at, x, y)
        return observation, {}

    def step(
        self, action: Any, *, push: Any = None, disturbance: Any = None
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One step; ``action`` is any two numbers (clipped and scaled to
        unit length by the simulator).

        An adversary acts through the keywords (call them on
        ``env.unwrapped``: Gymnasium's wrappers pass the action alone):
        ``push=(p_x, p_y)`` is added to the field at the vehicle's position,
        as the worst-case attacker and nature on top of a field push;
        ``disturbance=(d_x, d_y)`` takes the field's place, as the paper's
        nature does in its robust training. At most one of the two;
        ``nature_push`` and ``angle_push`` turn a player's action into a push
        as the Rust trainers do."""
        observation, reward, terminated, truncated = self._env.step(
            action, push=push, disturbance=disturbance
        )
        if self._frames is not None:
            x, y, _, _ = self._env.state
            self._frames.moved(x, y)
        return observation, reward, terminated, truncated, {}

    def render(self) -> np.ndarray | None:
        """The frame of the episode so far, ``(480, 480, 3)`` ``uint8`` RGB,
        under ``render_mode="rgb_array"``; ``None`` (with Gymnasium's
        warning) without a render mode."""
        if self._frames is None:
            gym.logger.warn(
                "UnderwaterNavEnv.render: no render mode was given; make the env with render_mode='rgb_array'"
            )
            return None
        if isinstance(self._env, Closed):
            raise closed_error(type(self).__name__)
        return self._frames.frame()

    @property
    def state(self) -> tuple[float, float, float, float]:
        """The vehicle's state ``(x, y, v_x, v_y)``."""
        return self._env.state

    @property
    def steps(self) -> int:
        """The steps taken in the current episode."""
        return self._env.steps

    def disturbance_at(self, x: float, y: float) -> tuple[float, float]:
        """The current episode's field at ``(x, y)``."""
        return self._env.disturbance_at(x, y)

    def close(self) -> None:
        """Releases the simulator (:class:`Closed`): any later use raises
        ``RuntimeError``; closing again does nothing."""
        # Closed stands in for the simulator: every use of it raises. A
        # field not yet drawn holds the simulator: dropped.
        self._env = cast(_core.NavEnv, Closed(type(self).__name__))
        if self._frames is not None:
            self._frames.forget()
        super().close()

    def __copy__(self) -> NoReturn:
        """Refused (:func:`refuse_copy`)."""
        refuse_copy(self)
