"""The vector environment: ``gymnasium.vector.VectorEnv`` around the Rust
``BatchEnv``."""

from __future__ import annotations

import functools
import threading
from typing import Any, Callable, TypeVar, NoReturn, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from .render import RENDER_FPS, Trails, view_half_width
from .envs import (
    Closed,
    closed_error,
    action_space,
    check_seed,
    entropy_seed,
    observation_space,
    refuse_copy,
    refuse_render_mode,
    time_limited_config,
)

MAX_ENVS = _core.MAX_ENVS
"""The most environments one vector env holds (as many as a held-out suite
has starts; the Rust ``BatchEnv`` binding's bound)."""


_Method = TypeVar("_Method", bound=Callable[..., Any])

# PyO3's messages when a call finds the Rust batch in use (a step runs
# without the GIL, so another thread may call in meanwhile).
_IN_USE = ("Already borrowed", "Already mutably borrowed")


def _one_thread_at_a_time(method: _Method) -> _Method:
    """Refuses a call made while another thread's call runs, and says so
    plainly: the env's own lock, taken without waiting, and PyO3's "Already
    borrowed" for a call that reaches the Rust batch anyway. The refused
    call changes nothing."""

    def in_use() -> RuntimeError:
        return RuntimeError(
            f"UnderwaterNavVectorEnv.{method.__name__}: the env is in use by another thread "
            "(a step runs without the GIL); one vector env takes one call at a time: give each "
            "thread its own env, or hold a lock around the calls"
        )

    @functools.wraps(method)
    def checked(self: Any, *args: Any, **kwargs: Any) -> Any:
        lock: threading.Lock = self._calls
        if not lock.acquire(blocking=False):
            raise in_use()
        try:
            return method(self, *args, **kwargs)
        except RuntimeError as err:
            if str(err) not in _IN_USE:
                raise
            raise in_use() from None
        finally:
            lock.release()

    return checked  # type: ignore[return-value]


def ignoring_rows(values: Any, rows: np.ndarray, name: str) -> np.ndarray:
    """``values`` (``(num_envs, 2)``) as a float64 copy with ``rows`` zero,
    for a step that ignores them; other shapes are left to the step to
    refuse, naming ``name``."""
    array = np.array(values, dtype=np.float64)
    if array.shape != (len(rows), 2):
        raise ValueError(f"{name} must have shape (num_envs, 2) = ({len(rows)}, 2), got shape {array.shape}")
    array[rows] = 0.0
    return array


def check_autoreset_mode(mode: Any) -> AutoresetMode:
    """The autoreset mode ``mode`` names (an ``AutoresetMode`` or its value,
    ``"SameStep"`` or ``"NextStep"``); ``ValueError`` for another, naming
    the two (``DISABLED`` is not offered: the simulator resets by itself)."""
    try:
        named = AutoresetMode(mode)
    except ValueError:
        named = None
    if named not in (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP):
        raise ValueError(
            f"autoreset_mode must be AutoresetMode.SAME_STEP or AutoresetMode.NEXT_STEP "
            f"('SameStep' or 'NextStep'), got {mode!r}"
        )
    return named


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
    Gymnasium's vector observation wrappers refuse this mode.

    ``autoreset_mode=AutoresetMode.NEXT_STEP`` (or ``"NextStep"``):
    Gymnasium's default mode instead, as ``SyncVectorEnv`` in it. The step
    that ends an episode returns its last observation; the next step spends
    that environment on its reset (its action ignored): the new episode's
    first observation, reward 0, neither terminated nor truncated; ``infos``
    is ``{}``. The batch itself autoresets on the next step
    (``BatchEnv(next_step=True)``), its RNG drawn then, so a ``reset`` in
    between draws as ``SyncVectorEnv``'s does, and :meth:`steps` reads the
    ended episode's length until the reset.

    ``max_episode_steps``: the time limit (the config key of that name),
    as ``gym.make_vec(..., max_episode_steps=k)`` hands it.

    ``render_mode="rgb_array"``: :meth:`render` returns one frame an
    environment, each the frame its single env (``UnderwaterNavEnv(stream=i)``
    seeded alike) would draw, as ``SyncVectorEnv`` does; the frame after a
    step that ended an episode is the next episode's first (same-step
    autoreset), so an ended episode's last segment is not drawn, as
    Gymnasium's vector ``RecordVideo`` warns; under next-step autoreset it
    is the ended episode's whole path, under its own field, as there. A
    step records each position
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

    # Boxes, not Gymnasium's `Space[Any]`: `.shape[0]`, `.low` type-check.
    single_observation_space: spaces.Box
    single_action_space: spaces.Box
    observation_space: spaces.Box
    action_space: spaces.Box

    def __init__(
        self,
        num_envs: int,
        disturbance: Any = None,
        memory: Any = None,
        config: dict[str, Any] | _core.EnvConfig | None = None,
        dtype: Any = np.float64,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
    ) -> None:
        refuse_render_mode(render_mode, ("rgb_array",))
        check_num_envs(num_envs)
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.config = time_limited_config(disturbance, memory, config, max_episode_steps)
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.float32, np.float64):
            raise ValueError(f"dtype must be float32 or float64, got {self.dtype}")
        self.num_envs = int(num_envs)
        self.metadata = {
            "autoreset_mode": self.autoreset_mode,
            "render_modes": ["rgb_array"],
            "render_fps": RENDER_FPS,
        }
        self.render_mode = render_mode
        self._trails = (
            Trails(self.num_envs, view_half_width(self.config), self.config.goal_radius)
            if render_mode == "rgb_array"
            else None
        )
        # Held by every public call but close (`_one_thread_at_a_time`).
        self._calls = threading.Lock()
        self.single_observation_space = observation_space(self.config, self.dtype)
        self.single_action_space = action_space()
        # `batch_space` of a Box is a Box (typed as any Space).
        self.observation_space = cast(spaces.Box, batch_space(self.single_observation_space, self.num_envs))
        self.action_space = cast(spaces.Box, batch_space(self.single_action_space, self.num_envs))
        self._batch = _core.BatchEnv(
            self.config,
            self.num_envs,
            entropy_seed(),
            float32=self.dtype == np.float32,
            next_step=self.autoreset_mode == AutoresetMode.NEXT_STEP,
        )
        self._reset_once = False
        # Next-step autoreset: the environments whose episode ended in the
        # last step, which the batch resets in the next (it waits till then);
        # `None` where none did.
        self._resetting: np.ndarray | None = None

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
        self._resetting = None
        self._record(None, reset=True)
        return observations, {}

    def _record(self, started: np.ndarray | None, reset: bool = False) -> None:
        """Under a render mode, every environment's position, a new
        episode's start where ``started`` is set (everywhere after a
        ``reset``; nowhere if ``None``)."""
        if self._trails is not None:
            self._trails.record(self._batch.states()[:, :2], started, reset)

    @_one_thread_at_a_time
    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame an environment, each ``(480, 480, 3)`` ``uint8`` RGB,
        under ``render_mode="rgb_array"``; ``None`` (with Gymnasium's
        warning) without a render mode; ``RuntimeError`` once closed. Each
        environment keeps its own canvas (0.7 MB) once it is drawn."""
        if self.render_mode is None:
            gym.logger.warn(
                "UnderwaterNavVectorEnv.render: no render mode was given; make the env with render_mode='rgb_array'"
            )
            return None
        if self._trails is None:
            if isinstance(self._batch, Closed):
                raise closed_error(type(self).__name__)
            raise RuntimeError(
                "UnderwaterNavVectorEnv.render: render_mode was set after the env was made without one; "
                "make it with render_mode='rgb_array'"
            )
        batch = self._batch
        return self._trails.frames(lambda i: functools.partial(batch.disturbance_at, i))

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
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._step_next(actions, pushes, disturbances)
        observations, rewards, terminated, truncated, final_obs, ended = self._batch.step(
            actions, pushes=pushes, disturbances=disturbances
        )
        self._record(ended)
        if final_obs is None or ended is None:
            return observations, rewards, terminated, truncated, {}
        infos: dict[str, Any] = {
            "final_obs": final_obs,
            "_final_obs": ended,
            "final_info": {},
            "_final_info": ended.copy(),
        }
        return observations, rewards, terminated, truncated, infos

    def _step_next(
        self, actions: Any, pushes: Any, disturbances: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """:meth:`step` under next-step autoreset: an environment whose
        episode ended in the last step is reset now and not stepped (its
        action, push or disturbance ignored, whatever it holds) and returns
        its new episode's first observation with reward 0, neither
        terminated nor truncated; one whose episode ends now returns that
        episode's last observation (the batch waits there). ``infos`` is
        ``{}``, as ``SyncVectorEnv``'s of these environments."""
        resetting = self._resetting
        if resetting is not None:
            # Their rows are ignored: whatever they hold is not checked.
            actions = ignoring_rows(actions, resetting, "actions")
            pushes = None if pushes is None else ignoring_rows(pushes, resetting, "pushes")
            disturbances = None if disturbances is None else ignoring_rows(disturbances, resetting, "disturbances")
        observations, rewards, terminated, truncated, _, ended = self._batch.step(
            actions, pushes=pushes, disturbances=disturbances
        )
        # The batch returns the mask only where an episode ended.
        self._resetting = ended
        self._record(resetting)
        return observations, rewards, terminated, truncated, {}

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
        # Closed stands in for the simulator: every use of it raises. The
        # frames go too (their canvases; a field not yet drawn holds the batch).
        self._batch = cast(_core.BatchEnv, Closed(type(self).__name__))
        self._trails = None
