"""Obstacles: axis-aligned rectangles, simple polygons and cell masks, with vectorised
containment.

Containment is *closed* (a point on an obstacle's boundary is inside): a vehicle parked on a
quay wall is treated as in the wall, which is the safe reading of an ambiguous position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from driftfleet.workers.errors import PlanningError

# (point, edge) pairs evaluated at once by `Polygon.contains`: ~20 temporaries of this many
# float64 values bound its working memory (about 40 MB).
_PAIR_CHUNK = 1 << 18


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

        Even-odd ray casting; points on an edge are detected separately so that the
        closed-set convention holds exactly.

        Only (point, edge) pairs that can matter are evaluated: points outside the polygon's
        bounding box (plus a rounding margin) are outside, and an edge only concerns the
        points whose ``y`` lies in its ``y`` range (found by binary search over the points
        sorted by ``y``). The pairs are processed in chunks of at most ``_PAIR_CHUNK``, so
        memory stays bounded whatever the number of points and vertices. Every pair is
        evaluated with the same floating-point expressions as the dense
        ``(points x edges)`` formulation, so the mask is identical to it.
        """
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        k = p.shape[0]
        out = np.zeros(k, dtype=bool)
        if k == 0:
            return out
        v = np.asarray(self.vertices, dtype=float)
        w = np.roll(v, -1, axis=0)
        ax, ay, bx, by = v[:, 0], v[:, 1], w[:, 0], w[:, 1]
        # Outside the box (widened far beyond rounding error) there is no edge within the
        # on-edge slack, and every edge straddling the point's row lies on the same side
        # of it, so the crossing count is even: the dense test says "outside" there too.
        margin = 1e-9 * (1.0 + float(np.abs(v).max()))
        lo, hi = v.min(axis=0) - margin, v.max(axis=0) + margin
        cand = np.flatnonzero(
            (p[:, 0] >= lo[0]) & (p[:, 0] <= hi[0]) & (p[:, 1] >= lo[1]) & (p[:, 1] <= hi[1])
        )
        if cand.size == 0:
            return out
        cand = cand[np.argsort(p[cand, 1], kind="stable")]
        cx, cy = p[cand, 0], p[cand, 1]
        # Edge e can only concern sorted points first[e]..last[e]-1: outside its y range
        # (with the on-edge slack) it neither straddles the point's row nor is within reach.
        y_lo = np.minimum(ay, by) - 1e-12
        y_hi = np.maximum(ay, by) + 1e-12
        first = np.searchsorted(cy, y_lo, side="left")
        count = np.maximum(np.searchsorted(cy, y_hi, side="right") - first, 0)
        ends = np.cumsum(count)
        total = int(ends[-1])
        crossings = np.zeros(cand.size, dtype=np.int64)
        on_edge = np.zeros(cand.size, dtype=bool)
        for s0 in range(0, total, _PAIR_CHUNK):
            pair = np.arange(s0, min(total, s0 + _PAIR_CHUNK), dtype=np.int64)
            e = np.searchsorted(ends, pair, side="right")
            i = first[e] + (pair - (ends[e] - count[e]))
            px, py = cx[i], cy[i]
            eax, eay, ebx, eby = ax[e], ay[e], bx[e], by[e]
            straddles = (eay > py) != (eby > py)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = eax + (py - eay) * (ebx - eax) / (eby - eay)
            crossings += np.bincount(i[straddles & (px < x_cross)], minlength=cand.size)
            # On-edge test: collinear with the edge and within its bounding box.
            cross = (ebx - eax) * (py - eay) - (eby - eay) * (px - eax)
            scale = np.hypot(ebx - eax, eby - eay) + 1e-300
            on_line = np.abs(cross) / scale <= 1e-9 * (1.0 + np.abs(px) + np.abs(py))
            in_box = (
                (px >= np.minimum(eax, ebx) - 1e-12)
                & (px <= np.maximum(eax, ebx) + 1e-12)
                & (py >= np.minimum(eay, eby) - 1e-12)
                & (py <= np.maximum(eay, eby) + 1e-12)
            )
            on_edge[i[on_line & in_box]] = True
        out[cand] = (crossings % 2 == 1) | on_edge
        return out


@dataclass(frozen=True, eq=False)
class CellMask:
    """Blocked cells of a raster: ``blocked[j, i]`` covers the square
    ``[x0 + i*s, x0 + (i+1)*s) x [y0 + j*s, y0 + (j+1)*s)`` with ``(x0, y0) = origin`` and
    ``s = cell_size``. Land taken from a current dataset and shapes rasterised elsewhere
    (GeoJSON polygons with holes) arrive as one mask aligned with the planning grid, so the
    planner blocks exactly the cells the caller chose. Outside the raster nothing is blocked.
    """

    origin: tuple[float, float]
    cell_size: float
    blocked: np.ndarray

    def __post_init__(self) -> None:
        mask = np.array(self.blocked, dtype=bool)
        if mask.ndim != 2 or not np.isfinite(self.cell_size) or self.cell_size <= 0:
            raise PlanningError("a cell mask needs a 2-D raster and a positive cell size",
                                ("obstacles",))
        mask.setflags(write=False)
        object.__setattr__(self, "blocked", mask)
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask of the ``(k, 2)`` points that fall in a blocked cell."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        ny, nx = self.blocked.shape
        with np.errstate(invalid="ignore"):
            i = np.floor((p[:, 0] - self.origin[0]) / self.cell_size)
            j = np.floor((p[:, 1] - self.origin[1]) / self.cell_size)
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        out = np.zeros(p.shape[0], dtype=bool)
        out[inside] = self.blocked[j[inside].astype(np.intp), i[inside].astype(np.intp)]
        return out


Obstacle = Rectangle | Polygon | CellMask


def inside_any(obstacles: tuple[Obstacle, ...], xy: np.ndarray) -> np.ndarray:
    """Mask of the ``(k, 2)`` points inside at least one obstacle."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    mask = np.zeros(p.shape[0], dtype=bool)
    for obstacle in obstacles:
        mask |= obstacle.contains(p)
    return mask
