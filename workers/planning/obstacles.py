"""Obstacles: axis-aligned rectangles and simple polygons, with vectorised containment.

Containment is *closed* (a point on an obstacle's boundary is inside): a vehicle parked on a
quay wall is treated as in the wall, which is the safe reading of an ambiguous position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workers.errors import PlanningError


@dataclass(frozen=True)
class Rectangle:
    """The closed box ``[x[0], x[1]] x [y[0], y[1]]`` (metres)."""

    x: tuple[float, float]
    y: tuple[float, float]

    def __post_init__(self) -> None:
        x = tuple(float(c) for c in self.x)
        y = tuple(float(c) for c in self.y)
        if len(x) != 2 or len(y) != 2 or not all(np.isfinite(x + y)):
            raise PlanningError("a rectangle needs finite x and y intervals", ("obstacles",))
        if x[0] > x[1] or y[0] > y[1]:
            raise PlanningError(f"empty rectangle x={x}, y={y}", ("obstacles",))
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask of the ``(k, 2)`` points inside (or on) the rectangle."""
        p = np.asarray(xy, dtype=float)
        return (
            (p[:, 0] >= self.x[0])
            & (p[:, 0] <= self.x[1])
            & (p[:, 1] >= self.y[0])
            & (p[:, 1] <= self.y[1])
        )


@dataclass(frozen=True)
class Polygon:
    """A simple polygon given by its vertices in order (closing edge implied)."""

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3 or not np.all(np.isfinite(v)):
            raise PlanningError("a polygon needs at least three finite vertices", ("obstacles",))
        object.__setattr__(self, "vertices", tuple(tuple(row) for row in v.tolist()))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask of the ``(k, 2)`` points inside (or on the boundary of) the polygon.

        Even-odd ray casting, vectorised over points and edges; points on an edge are
        detected separately so that the closed-set convention holds exactly.
        """
        p = np.asarray(xy, dtype=float)
        if p.shape[0] == 0:
            return np.zeros(0, dtype=bool)
        v = np.asarray(self.vertices)
        a = v[None, :, :]
        b = np.roll(v, -1, axis=0)[None, :, :]
        px = p[:, 0:1]
        py = p[:, 1:2]
        ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
        straddles = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
        inside = np.count_nonzero(straddles & (px < x_cross), axis=1) % 2 == 1
        # On-edge test: collinear with the edge and within its bounding box.
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        scale = np.hypot(bx - ax, by - ay) + 1e-300
        on_line = np.abs(cross) / scale <= 1e-9 * (1.0 + np.abs(px) + np.abs(py))
        in_box = (
            (px >= np.minimum(ax, bx) - 1e-12)
            & (px <= np.maximum(ax, bx) + 1e-12)
            & (py >= np.minimum(ay, by) - 1e-12)
            & (py <= np.maximum(ay, by) + 1e-12)
        )
        return inside | np.any(on_line & in_box, axis=1)


Obstacle = Rectangle | Polygon


def inside_any(obstacles: tuple[Obstacle, ...], xy: np.ndarray) -> np.ndarray:
    """Mask of the ``(k, 2)`` points inside at least one obstacle."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    mask = np.zeros(p.shape[0], dtype=bool)
    for obstacle in obstacles:
        mask |= obstacle.contains(p)
    return mask
