"""Drift fields: the current ``v_c(x, y)`` of eq. (1), sampled many points at a time.

Every field is a frozen dataclass with ``sample(xy) -> (k, 2)`` so that the graph builder can
evaluate the current at every move's midpoint in one numpy call instead of a Python loop.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError

#: Slack (in grid spacings) allowed when a sample lies on the edge of a ``GridField``; points
#: computed as cell centres or midpoints may overshoot the last node by rounding only.
GRID_EDGE_TOLERANCE = 1e-9


def _as_points(xy: np.ndarray) -> np.ndarray:
    points = np.asarray(xy, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"expected points of shape (k, 2), got {points.shape}")
    return points


def _pair(value: object, name: str) -> tuple[float, float]:
    pair = tuple(float(c) for c in np.asarray(value, dtype=float).reshape(-1))
    if len(pair) != 2 or not all(np.isfinite(pair)):
        raise PlanningError(f"{name} must be two finite numbers", ("field", name))
    return pair[0], pair[1]


@dataclass(frozen=True)
class UniformField:
    """The same current ``velocity`` (m/s) everywhere."""

    velocity: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", _pair(self.velocity, "velocity"))

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Current at each of the ``(k, 2)`` points, shape ``(k, 2)``."""
        points = _as_points(xy)
        return np.broadcast_to(np.asarray(self.velocity), points.shape).copy()


@dataclass(frozen=True)
class LinearField:
    """``v_c(x, y) = gradient @ [x, y] + offset``; the paper uses gradient
    ``[[3e-4, 2e-4], [-2e-4, 3e-4]]`` and offset 0 (Section 7)."""

    gradient: tuple[tuple[float, float], tuple[float, float]]
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        g = np.asarray(self.gradient, dtype=float)
        if g.shape != (2, 2) or not np.all(np.isfinite(g)):
            raise PlanningError("gradient must be a finite 2x2 matrix", ("field", "gradient"))
        object.__setattr__(self, "gradient", (tuple(g[0].tolist()), tuple(g[1].tolist())))
        object.__setattr__(self, "offset", _pair(self.offset, "offset"))

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Current at each of the ``(k, 2)`` points, shape ``(k, 2)``."""
        points = _as_points(xy)
        (a, b), (c, d) = self.gradient
        # Written out: numpy's matmul with an inner size of 2 is several times slower.
        out = np.empty_like(points)
        out[:, 0] = a * points[:, 0] + b * points[:, 1] + self.offset[0]
        out[:, 1] = c * points[:, 0] + d * points[:, 1] + self.offset[1]
        return out


@dataclass(frozen=True, eq=False)
class GridField:
    """Current given on a regular grid: ``u[j, i], v[j, i]`` at
    ``(origin_x + i * spacing, origin_y + j * spacing)``, bilinear in between.

    Outside the grid the current is unknown, and sampling there raises ``PlanningError``
    rather than silently returning zero, which would invent a calm sea.
    Equality and hashing use the array contents, so equal fields share a cache entry.
    """

    origin: tuple[float, float]
    spacing: float
    u: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", _pair(self.origin, "origin"))
        spacing = float(self.spacing)
        if not np.isfinite(spacing) or spacing <= 0:
            raise PlanningError("spacing must be positive", ("field", "spacing"))
        object.__setattr__(self, "spacing", spacing)
        for name in ("u", "v"):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
                raise PlanningError(f"{name} must be a 2-D array of at least 2x2", ("field", name))
            if not np.all(np.isfinite(arr)):
                raise PlanningError(f"{name} must be finite", ("field", name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.u.shape != self.v.shape:
            raise PlanningError("u and v must have the same shape", ("field", "v"))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridField):
            return NotImplemented
        return (
            self.origin == other.origin
            and self.spacing == other.spacing
            and np.array_equal(self.u, other.u)
            and np.array_equal(self.v, other.v)
        )

    def __hash__(self) -> int:
        return hash((self.origin, self.spacing, self.u.shape, self.u.tobytes(), self.v.tobytes()))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` covered by the grid nodes."""
        ny, nx = self.u.shape
        ox, oy = self.origin
        return ox, oy, ox + (nx - 1) * self.spacing, oy + (ny - 1) * self.spacing

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear current at each of the ``(k, 2)`` points.

        Raises
        ------
        PlanningError
            If any point lies outside the grid (path ``("field",)``).
        """
        points = _as_points(xy)
        ny, nx = self.u.shape
        fx = (points[:, 0] - self.origin[0]) / self.spacing
        fy = (points[:, 1] - self.origin[1]) / self.spacing
        tol = GRID_EDGE_TOLERANCE
        outside = (fx < -tol) | (fx > nx - 1 + tol) | (fy < -tol) | (fy > ny - 1 + tol)
        outside |= ~(np.isfinite(fx) & np.isfinite(fy))
        if np.any(outside):
            x, y = points[np.argmax(outside)]
            raise PlanningError(
                f"the current is unknown at ({x:g}, {y:g}): outside the field grid {self.bounds}",
                ("field",),
            )
        fx = np.clip(fx, 0.0, nx - 1)
        fy = np.clip(fy, 0.0, ny - 1)
        # The last node belongs to the cell to its left/below so that i0 + 1 stays in range.
        i0 = np.minimum(np.floor(fx).astype(np.intp), nx - 2)
        j0 = np.minimum(np.floor(fy).astype(np.intp), ny - 2)
        tx = (fx - i0)[:, None]
        ty = (fy - j0)[:, None]
        out = np.empty_like(points)
        for col, arr in enumerate((self.u, self.v)):
            a00 = arr[j0, i0][:, None]
            a10 = arr[j0, i0 + 1][:, None]
            a01 = arr[j0 + 1, i0][:, None]
            a11 = arr[j0 + 1, i0 + 1][:, None]
            val = (1 - ty) * ((1 - tx) * a00 + tx * a10) + ty * ((1 - tx) * a01 + tx * a11)
            out[:, col] = val[:, 0]
        return out


@dataclass(frozen=True, eq=False)
class TimeVaryingField:
    """A current that changes in time: ``frames[k]`` holds at ``times[k]`` (seconds after the
    mission start, strictly increasing), linear in time between two samples and held before
    the first and after the last (DESIGN 2c "Time").

    Every frame is of one kind; grid frames share their origin, spacing and shape, so one
    kernel layout (``kind``, parameters and arrays per time) serves all of them. ``sample``
    is the current at the mission start (``t = 0``), so code that checks coverage or draws
    the field without a time sees the field as the mission begins.
    """

    times: tuple[float, ...]
    frames: tuple[UniformField | LinearField | GridField, ...]

    def __post_init__(self) -> None:
        times = tuple(float(t) for t in self.times)
        frames = tuple(self.frames)
        if len(times) < 2 or len(times) != len(frames):
            raise PlanningError(
                "a time-varying field needs two or more times, one frame each", ("field", "times")
            )
        if not all(np.isfinite(times)) or any(b <= a for a, b in itertools.pairwise(times)):
            raise PlanningError("field times must be finite and increasing", ("field", "times"))
        kinds = {type(f) for f in frames}
        if len(kinds) != 1 or not kinds <= {UniformField, LinearField, GridField}:
            raise PlanningError("every time of a field must be of one kind", ("field",))
        if isinstance(frames[0], GridField):
            first = frames[0]
            for k, f in enumerate(frames):
                assert isinstance(f, GridField)
                if (f.origin, f.spacing, f.u.shape) != (first.origin, first.spacing, first.u.shape):
                    raise PlanningError(
                        "grid frames must share origin, spacing and shape", ("field", "u", k)
                    )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "frames", frames)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TimeVaryingField):
            return NotImplemented
        return self.times == other.times and self.frames == other.frames

    def __hash__(self) -> int:
        return hash((self.times, self.frames))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The grid frames' bounds (``GridField.bounds``)."""
        first = self.frames[0]
        if not isinstance(first, GridField):
            raise AttributeError("only grid frames have bounds")
        return first.bounds

    def bracket(self, t: float) -> tuple[int, int, float]:
        """``(k0, k1, w)``: the current at ``t`` is ``(1 - w) * frames[k0] + w * frames[k1]``."""
        times = self.times
        if t <= times[0]:
            return 0, 0, 0.0
        if t >= times[-1]:
            last = len(times) - 1
            return last, last, 0.0
        k1 = int(np.searchsorted(times, t, side="right"))
        k0 = k1 - 1
        return k0, k1, (t - times[k0]) / (times[k1] - times[k0])

    def sample_at(self, xy: np.ndarray, t: float) -> np.ndarray:
        """Current at the ``(k, 2)`` points at time ``t`` (s after the mission start)."""
        k0, k1, w = self.bracket(float(t))
        a = self.frames[k0].sample(xy)
        if w == 0.0:
            return a
        return (1.0 - w) * a + w * self.frames[k1].sample(xy)

    def sample(self, xy: np.ndarray) -> np.ndarray:
        """The current at the mission start (see the class docstring)."""
        return self.sample_at(xy, 0.0)

    def at(self, t: float) -> UniformField | LinearField | GridField:
        """The field frozen at time ``t``."""
        k0, k1, w = self.bracket(float(t))
        a, b = self.frames[k0], self.frames[k1]
        if w == 0.0:
            return a
        if isinstance(a, UniformField) and isinstance(b, UniformField):
            return UniformField(
                tuple((1 - w) * np.asarray(a.velocity) + w * np.asarray(b.velocity))
            )
        if isinstance(a, LinearField) and isinstance(b, LinearField):
            g = (1 - w) * np.asarray(a.gradient) + w * np.asarray(b.gradient)
            o = (1 - w) * np.asarray(a.offset) + w * np.asarray(b.offset)
            return LinearField(gradient=(tuple(g[0]), tuple(g[1])), offset=tuple(o))
        assert isinstance(a, GridField) and isinstance(b, GridField)
        return GridField(a.origin, a.spacing, (1 - w) * a.u + w * b.u, (1 - w) * a.v + w * b.v)


FrozenField = UniformField | LinearField | GridField
"""A field that does not change in time."""
Field = UniformField | LinearField | GridField | TimeVaryingField
"""Any current the planner takes."""
