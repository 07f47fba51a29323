"""The vector environment: ``gymnasium.vector.VectorEnv`` around the Rust
``BatchEnv``."""

from __future__ import annotations

import functools
from typing import Any, Callable, TypeVar, NoReturn, cast

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from .render import RENDER_FPS, Frames, view_half_width
from .envs import (
    Closed,
    action_space,
    check_seed,
    entropy_seed,
    make_config,
    observation_space,
    refuse_copy,
    refuse_render_mode,
)

MAX_ENVS = _core.MAX_ENVS
"""The most environments one vector env holds (as many as a held-out suite
has starts; the Rust ``BatchEnv`` binding's bound)."""


_Method = TypeVar("_Method", bound=Callable[..., Any])

# Under a render mode, the steps recorded between two hand-overs to the
# environments' frames (`UnderwaterNavVectorEnv._record`).
_FLUSH_EVERY = 256

# PyO3's messages when a call finds the Rust batch in use (a step runs
# without the GIL, so another thread may call in meanwhile).
_IN_USE = ("Already borrowed", "Already mutably borrowed")


def _one_thread_at_a_time(method: _Method) -> _Method:
    """Says plainly that the env was called from two threads at once, where
    PyO3 says "Already borrowed": the call is refused and changes nothing."""

    @functools.wraps(method)
    def checked(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except RuntimeError as err:
            if str(err) not in _IN_USE:
                raise
            raise RuntimeError(
                f"UnderwaterNavVectorEnv.{method.__name__}: the env is in use by another thread "
                "(a step runs without the GIL); one vector env takes one call at a time: give each "
                "thread its own env, or hold a lock around the calls"
            ) from None

    return checked  # type: ignore[return-value]


def check_num_envs(num_envs: Any) -> None:
    """``ValueError`` unless ``num_envs`` is an integer in ``1..=MAX_ENVS``,
    checked before anything is allocated."""
    if (
        isinstance(num_envs, (bool, np.bool_))
        or not isinstance(num_envs, (int, np.integer))
        or not 1 <= num_envs <= MAX_ENVS
    ):
        raise ValueError(f"num_envs must be a positive integer, at most {MAX_ENVS}, got {num_envs!r}")


class UnderwaterNavVectorEnv(VectorEnv):
    """``num_envs`` navigation environments stepped together by the Rust
    ``dynamics::BatchEnv``: one call per step, NumPy arrays in and out, no
    Python loop over environments.

    Autoreset: ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``),
    the simulator's own. An environment whose episode ends in a step is
    reset in that same step: the observation ``step`` returns for it is the
    first of its new episode, and ``terminated``/``truncated`` and the reward
    are those of the step that ended the old one. When at least one episode
    ended, ``infos`` holds, as Gymnasium's ``SyncVectorEnv`` in this mode:

    - ``infos["final_obs"]``: the last observation of each ended episode
      (bootstrap from it at a truncation), an ``(num_envs, obs_dim)`` array
      whose other rows are zero (Gymnasium's is an object array holding
      ``None`` there; rows, masks and ``np.stack(final_obs[mask])`` read the
      same);
    - ``infos["_final_obs"]``: the mask of the ended environments;
    - ``infos["final_info"] = {}`` and ``infos["_final_info"]`` (the single
      environment's step info is empty).

    No step is ever spent on a reset, so there is no ``reset_mask`` option.

    ``render_mode="rgb_array"``: :meth:`render` returns one frame an
    environment, each the frame its single env (``UnderwaterNavEnv(stream=i)``
    seeded alike) would draw, as ``SyncVectorEnv`` does; the frame after a
    step that ended an episode is the next episode's first (same-step
    autoreset), so an ended episode's last segment is not drawn, as
    Gymnasium's vector ``RecordVideo`` warns. A step records each position
    only; the drawing waits for :meth:`render`.

    Seeding: ``reset(seed=s)`` makes environment ``i`` draw its starts from
    the Rust ``env_rng(s, i)`` (stream ``i`` of seed ``s``), exactly as
    ``UnderwaterNavEnv(stream=i)`` after ``reset(seed=s)``, whatever
    ``num_envs``. A list of seeds is refused: the batch takes one seed.

    Given starts: ``reset(options={"starts": starts})``, ``starts`` of shape
    ``(num_envs, 4)``, starts environment ``i`` from ``starts[i] = (x, y,
    v_x, v_y)``, used as given (the Rust ``BatchEnv::reset_env_to``; under
    domain randomisation each field is drawn now), as
    ``UnderwaterNavEnv.reset(options={"start": starts[i]})`` does; the
    episodes after it draw from each environment's RNG. With ``seed=s`` as
    well, the batch is first reset as by ``reset(seed=s)`` and then started
    from ``starts``: environment ``i`` then replays ``UnderwaterNavEnv(
    stream=i)`` after ``reset(seed=s)`` and ``reset(options={"start":
    starts[i]})``. A wrong shape or a non-finite start raises ``ValueError``
    and changes nothing.
    """

    def __init__(
        self,
        num_envs: int,
        disturbance: Any = None,
        memory: Any = None,
        config: dict[str, Any] | _core.EnvConfig | None = None,
        dtype: Any = np.float64,
        render_mode: str | None = None,
    ) -> None:
        refuse_render_mode(render_mode, ("rgb_array",))
        check_num_envs(num_envs)
        self.config = make_config(disturbance, memory, config)
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype}")
        self.num_envs = int(num_envs)
        self.metadata = {
            "autoreset_mode": AutoresetMode.SAME_STEP,
            "render_modes": ["rgb_array"],
            "render_fps": RENDER_FPS,
        }
        self.render_mode = render_mode
        self._frames = (
            [Frames(view_half_width(self.config), self.config.goal_radius) for _ in range(self.num_envs)]
            if render_mode == "rgb_array"
            else None
        )
        # Under the render mode, the positions and episode starts of the
        # steps not yet handed to `_frames` (`_record`, `_flush`).
        self._positions: list[np.ndarray] = []
        self._started: list[np.ndarray] = []
        self.single_observation_space = observation_space(self.config, self.dtype)
        self.single_action_space = action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._batch = _core.BatchEnv(
            self.config, self.num_envs, entropy_seed(), float32=self.dtype == np.float32
        )
        self._reset_once = False

    @_one_thread_at_a_time
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts a new episode in every environment: from
        ``options["starts"]`` (``(num_envs, 4)``) if given, else drawn from
        the Rust RNGs, re-seeded first when ``seed`` is given (see the class
        doc); returns the observations and an empty info."""
        if isinstance(seed, (list, tuple)):
            raise ValueError(
                "UnderwaterNavVectorEnv takes one seed for the whole batch (environment i "
                "draws from stream i of it), not a list"
            )
        options = options or {}
        unknown = set(options) - {"starts"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}: the only option is 'starts'")
        if seed is not None:
            seed = check_seed(seed)
        if "starts" in options:
            starts = np.asarray(options["starts"], dtype=np.float64)
            if starts.shape != (self.num_envs, 4):
                raise ValueError(
                    f"options['starts'] must hold one start (x, y, v_x, v_y) per environment, "
                    f"shape (num_envs, 4) = ({self.num_envs}, 4), got shape {starts.shape}"
                )
            # The Rust side refuses a non-finite start before changing anything.
            observations = self._batch.reset_to(starts, seed)
        else:
            # The batch first: a reset it refuses (another thread's step)
            # leaves `np_random` as it was too.
            observations = self._batch.reset(seed)
        super().reset(seed=seed)
        self._reset_once = True
        self._record(None)
        return observations, {}

    def _record(self, started: np.ndarray | None) -> None:
        """Under a render mode, each environment's position: a new episode's
        start where ``started`` is set (everywhere if it is ``None``, after
        a reset), a step of its path elsewhere. Kept as arrays, and handed
        to each environment's frames every ``_FLUSH_EVERY`` steps or when a
        frame is asked for, so that a step costs no Python loop over the
        environments."""
        if self._frames is None:
            return
        self._positions.append(self._batch.states()[:, :2])
        self._started.append(np.ones(self.num_envs, dtype=bool) if started is None else started)
        if len(self._positions) >= _FLUSH_EVERY:
            self._flush()

    def _flush(self) -> None:
        """Hands the recorded steps to each environment's frames: from its
        latest episode start among them, if any (its earlier ones would not
        be drawn), else all of them."""
        if self._frames is None or not self._positions:
            return
        positions = np.stack(self._positions)
        started = np.stack(self._started)
        self._positions, self._started = [], []
        count = len(positions)
        last_start = np.where(started.any(axis=0), count - 1 - np.argmax(started[::-1], axis=0), -1)
        batch = self._batch
        for i, frames in enumerate(self._frames):
            first = int(last_start[i])
            if first >= 0:
                x, y = positions[first, i].tolist()
                # The environment's field now is its latest episode's.
                frames.start(functools.partial(batch.disturbance_at, i), x, y)
            frames.extend(positions[first + 1 :, i].tolist())

    @_one_thread_at_a_time
    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame an environment, each ``(480, 480, 3)`` ``uint8`` RGB,
        under ``render_mode="rgb_array"``; ``None`` (with Gymnasium's
        warning) without a render mode. Each environment keeps its own
        canvas (0.7 MB) once it is drawn."""
        if self._frames is None:
            gym.logger.warn(
                "UnderwaterNavVectorEnv.render: no render mode was given; make the env with render_mode='rgb_array'"
            )
            return None
        self._flush()
        return tuple(frames.frame() for frames in self._frames)

    @_one_thread_at_a_time
    def step(
        self, actions: Any, *, pushes: Any = None, disturbances: Any = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every environment under ``actions``
        (``(num_envs, 2)``; copied before the step, which runs without the GIL,
        so another thread writing the array meanwhile changes nothing).

        An adversary acts through the keywords, each ``(num_envs, 2)``:
        ``pushes`` are added to the field at each position, ``disturbances``
        take the field's place (see ``UnderwaterNavEnv.step``); at most one
        of the two, checked before any environment moves. ``RuntimeError``
        before the first ``reset``, as for the single env."""
        if not self._reset_once:
            raise RuntimeError("UnderwaterNavVectorEnv.step: call reset first")
        observations, rewards, terminated, truncated, final_obs, ended = self._batch.step(
            actions, pushes=pushes, disturbances=disturbances
        )
        if self._frames is not None:
            self._record(np.zeros(self.num_envs, dtype=bool) if ended is None else ended)
        if final_obs is None or ended is None:
            return observations, rewards, terminated, truncated, {}
        infos: dict[str, Any] = {
            "final_obs": final_obs,
            "_final_obs": ended,
            "final_info": {},
            "_final_info": ended.copy(),
        }
        return observations, rewards, terminated, truncated, infos

    @_one_thread_at_a_time
    def episode_lengths(self) -> np.ndarray:
        """The length of the episode each environment ended in the last step
        (its return is minus this), 0 where none ended; signed (``int64``),
        so that ``-lengths`` is the return."""
        return self._batch.episode_lengths().astype(np.int64)

    @_one_thread_at_a_time
    def steps(self) -> np.ndarray:
        """The steps each environment has taken in its current episode (0
        right after a reset, so 0 before an episode's first step), ``int64``."""
        return self._batch.steps().astype(np.int64)

    @_one_thread_at_a_time
    def episodes_finished(self) -> np.ndarray:
        """How many episodes each environment has finished, ``int64``."""
        return self._batch.episodes_finished().astype(np.int64)

    def __copy__(self) -> NoReturn:
        """Refused (:func:`underwater_nav.envs.refuse_copy`)."""
        refuse_copy(self)

    def close_extras(self, **kwargs: Any) -> None:
        """Releases the batch (:class:`underwater_nav.envs.Closed`): its
        memory is freed, and any later use raises ``RuntimeError``."""
        # Closed stands in for the simulator: every use of it raises.
        self._batch = cast(_core.BatchEnv, Closed(type(self).__name__))
