"""Drift fields: the current ``v_c(x, y)`` of eq. (1), sampled many points at a time.

Every field is a frozen dataclass with ``sample(xy) -> (k, 2)`` so that the graph builder can
evaluate the current at every move's midpoint in one numpy call instead of a Python loop.
"""

from __future__ import annotations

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


Field = UniformField | LinearField | GridField
