"""Frames of an episode for ``render_mode="rgb_array"``: the field, the
goal, the path so far and the vehicle, drawn with NumPy alone (no plotting
library, no window).

The view is the square of the start distribution (``start_position_bound``,
10 m by default) with a margin; a path that leaves it is drawn to its edge.
The field is drawn as arrows on a grid, from the environment's own field at
the episode's start (an adversary's pushes are not in it); the arrow of the
strongest field on the grid is as long as a grid cell.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ._core import EnvConfig

FRAME_SIZE = 480
"""The frames' width and height in pixels."""

RENDER_FPS = 10
"""Frames per second of a recording: one a step of 0.1 s, real time."""

_BACKGROUND = (255, 255, 255)
_FIELD = (150, 185, 230)
_GOAL = (60, 170, 90)
_PATH = (70, 70, 70)
_VEHICLE = (215, 50, 40)
_GRID_CELLS = 12


def view_half_width(config: EnvConfig) -> float:
    """Half the width of the view of ``config``'s episodes: the start square
    with a margin, and at least the goal with one (starts all at the goal,
    ``start_position_bound = 0``, still make a view)."""
    return max(1.2 * config.start_position_bound, 1.5 * config.goal_radius)


class Frames:
    """Draws one environment's frames: the field's arrows once an episode
    (:meth:`start`), the path as it grows and the vehicle (:meth:`frame`).
    A reset and a step only record what to draw (:meth:`start`,
    :meth:`moved`): the drawing is done when a frame is asked for, the
    field once an episode and each segment of the path once, so that an
    environment made with a render mode it never renders (as SB3's
    ``make_vec_env`` makes them) steps at nearly its own speed."""

    def __init__(self, view_half_width: float, goal_radius: float, size: int = FRAME_SIZE) -> None:
        self.size = size
        if not (np.isfinite(view_half_width) and view_half_width > 0.0):
            raise ValueError(f"the view's half width must be finite and positive, got {view_half_width}")
        self.half_width = view_half_width
        self.goal_radius = goal_radius
        # Allocated when first drawn.
        self._canvas: NDArray[np.uint8] | None = None
        # Points (x, y), as tuples or as lists.
        self._path: list[tuple[float, float] | list[float]] = []
        # How many of the path's points are drawn on the canvas.
        self._drawn = 0
        # The episode's field, until its arrows are drawn.
        self._field: Callable[[float, float], tuple[float, float]] | None = None

    def _pixels(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """World ``(x, y)`` rows as pixel ``(column, row)`` rows, y upwards."""
        scale = (self.size - 1) / (2.0 * self.half_width)
        columns = (points[:, 0] + self.half_width) * scale
        rows = (self.half_width - points[:, 1]) * scale
        return np.stack([columns, rows], axis=1)

    def start(self, field_at: Callable[[float, float], tuple[float, float]], x: float, y: float) -> None:
        """A new episode from ``(x, y)`` under the field ``field_at``, read
        when the episode's first frame is drawn (an episode's field is the
        same at every step of it)."""
        self._field = field_at
        self._path = [(x, y)]
        self._drawn = 0

    def _draw_field(self, field_at: Callable[[float, float], tuple[float, float]]) -> None:
        """The canvas of a new episode: the field's arrows and the goal."""
        image = np.full((self.size, self.size, 3), _BACKGROUND, dtype=np.uint8)
        cell = 2.0 * self.half_width / _GRID_CELLS
        centres = -self.half_width + cell * (np.arange(_GRID_CELLS) + 0.5)
        tails = np.array([(cx, cy) for cy in centres for cx in centres])
        field = np.array([field_at(float(cx), float(cy)) for cx, cy in tails])
        strongest = float(np.max(np.hypot(field[:, 0], field[:, 1]))) if len(field) else 0.0
        if np.isfinite(strongest) and strongest > 0.0:
            arrows = field * (0.8 * cell / strongest)
            for tail, arrow in zip(tails, arrows):
                if np.hypot(arrow[0], arrow[1]) < 0.02 * cell:
                    continue
                head = tail + arrow
                _line(image, self._pixels(np.array([tail, head])), _FIELD, 1)
                # Two barbs a quarter of the arrow long.
                for turn in (2.6, -2.6):
                    c, s = np.cos(turn), np.sin(turn)
                    barb = 0.25 * np.array([c * arrow[0] - s * arrow[1], s * arrow[0] + c * arrow[1]])
                    _line(image, self._pixels(np.array([head, head + barb])), _FIELD, 1)
        _disk(image, self._pixels(np.zeros((1, 2)))[0], self.goal_radius * (self.size - 1) / (2 * self.half_width), _GOAL)
        self._canvas = image

    def moved(self, x: float, y: float) -> None:
        """The vehicle's position after a step."""
        self._path.append((x, y))

    def extend(self, points: list[list[float]]) -> None:
        """The vehicle's positions after several steps, ``[x, y]`` each."""
        self._path.extend(points)

    def forget(self) -> None:
        """Drops the episode's field before it is drawn (it may hold the
        simulator: :meth:`start`'s ``field_at``)."""
        self._field = None

    def frame(self) -> NDArray[np.uint8]:
        """The current frame, ``(size, size, 3)`` ``uint8`` RGB."""
        if self._field is not None:
            self._draw_field(self._field)
            self._field = None
        if self._canvas is None:
            self._canvas = np.full((self.size, self.size, 3), _BACKGROUND, dtype=np.uint8)
        if not self._path:
            return self._canvas.copy()
        new = self._pixels(np.array(self._path[max(self._drawn - 1, 0) :], dtype=np.float64))
        for a, b in zip(new[:-1], new[1:]):
            if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
                _line(self._canvas, np.array([a, b]), _PATH, 2)
        self._drawn = len(self._path)
        image = self._canvas.copy()
        if np.all(np.isfinite(new[-1])):
            _disk(image, new[-1], 5.0, _VEHICLE)
        return image


def _line(image: NDArray[np.uint8], ends: NDArray[np.float64], colour: tuple[int, int, int], width: int) -> None:
    """A segment between two pixel positions, ``width`` pixels wide, clipped
    to the image (a segment far outside it is skipped)."""
    size = image.shape[0]
    (c0, r0), (c1, r1) = ends
    if max(abs(c0), abs(r0), abs(c1), abs(r1)) > 100 * size:
        return
    count = int(max(abs(c1 - c0), abs(r1 - r0))) + 2
    columns = np.rint(np.linspace(c0, c1, count)).astype(np.int64)
    rows = np.rint(np.linspace(r0, r1, count)).astype(np.int64)
    for dc in range(width):
        for dr in range(width):
            cs, rs = columns + dc - width // 2, rows + dr - width // 2
            inside = (cs >= 0) & (cs < size) & (rs >= 0) & (rs < size)
            image[rs[inside], cs[inside]] = colour


def _disk(image: NDArray[np.uint8], centre: NDArray[np.float64], radius: float, colour: tuple[int, int, int]) -> None:
    """A filled disk at a pixel position (clipped to the image)."""
    size = image.shape[0]
    column, row = centre
    low_c, high_c = max(int(column - radius), 0), min(int(column + radius) + 1, size)
    low_r, high_r = max(int(row - radius), 0), min(int(row + radius) + 1, size)
    if low_c >= high_c or low_r >= high_r:
        return
    rs, cs = np.mgrid[low_r:high_r, low_c:high_c]
    inside = (cs - column) ** 2 + (rs - row) ** 2 <= radius**2
    image[rs[inside], cs[inside]] = colour


class Trails:
    """The frames of a vector env's environments: each environment's path in
    its current episode, all of them in one array, recorded by a step at
    the cost of a few array operations whatever the number of environments
    (:meth:`record`); each environment's :class:`Frames` is made, and
    handed its path, only when frames are asked for (:meth:`frames`).

    Memory: 16 bytes an environment a step of the longest episode running,
    the rows doubled from 16 as needed (2 KB an environment at the default
    101-step limit: 128 rows), and once drawn a canvas of 0.7 MB an
    environment."""

    def __init__(self, num_envs: int, view_half_width: float, goal_radius: float) -> None:
        self.num_envs = num_envs
        self._view = (view_half_width, goal_radius)
        # Point k of environment i's current episode: `_points[k, i]`.
        self._points = np.zeros((16, num_envs, 2), dtype=np.float64)
        self._lengths = np.zeros(num_envs, dtype=np.int64)
        # A count of each environment's episodes, and the episode (and how
        # many of its points) each environment's frames were last given.
        self._episodes = np.zeros(num_envs, dtype=np.int64)
        self._shown = np.full(num_envs, -1, dtype=np.int64)
        self._given = np.zeros(num_envs, dtype=np.int64)
        self._frames: list[Frames] | None = None
        self._columns = np.arange(num_envs)
        # The most points an environment's episode holds (`_lengths.max()`).
        self._longest = 0

    def record(self, positions: NDArray[np.float64], started: NDArray[np.bool_] | None, reset: bool = False) -> None:
        """Every environment's position ``(num_envs, 2)`` after a step or a
        reset: the first of a new episode where ``started`` is set (every
        environment after a ``reset``), the next of the path elsewhere
        (everywhere if ``started`` is ``None``)."""
        if reset:
            self._lengths[:] = 0
            self._episodes += 1
            self._longest = 0
        elif started is not None:
            self._lengths[started] = 0
            self._episodes[started] += 1
            self._longest = int(self._lengths.max())
        if self._longest >= len(self._points):
            grown = np.zeros((2 * len(self._points), self.num_envs, 2), dtype=np.float64)
            grown[: len(self._points)] = self._points
            self._points = grown
        self._points[self._lengths, self._columns] = positions
        self._lengths += 1
        self._longest += 1

    def frames(self, field_of: Callable[[int], Callable[[float, float], tuple[float, float]]]) -> tuple[NDArray[np.uint8], ...]:
        """Every environment's frame; ``field_of(i)`` is environment ``i``'s
        current field (read for an episode its frames have not drawn yet)."""
        if self._frames is None:
            self._frames = [Frames(*self._view) for _ in range(self.num_envs)]
        out = []
        for i, frames in enumerate(self._frames):
            length = int(self._lengths[i])
            if self._shown[i] != self._episodes[i]:
                x, y = self._points[0, i].tolist()
                frames.start(field_of(i), x, y)
                self._shown[i], self._given[i] = self._episodes[i], 1
            frames.extend(self._points[int(self._given[i]) : length, i].tolist())
            self._given[i] = length
            out.append(frames.frame())
        return tuple(out)
