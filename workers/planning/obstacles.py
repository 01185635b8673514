"""Obstacles: axis-aligned rectangles, simple polygons and cell masks, with vectorised
containment.

Containment is *closed* (a point on an obstacle's boundary is inside): a vehicle parked on a
quay wall is treated as in the wall, which is the safe reading of an ambiguous position.

Two forms of the same test: `contains` for arbitrary points (positions), and `cells_inside`
for the centres of a raster (the grid's rows and columns), which fills each cell row between
the crossings of that row's centre line with the edges (an even-odd scanline fill), so its cost
grows with the edge-row crossings, not with cells x edges.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError

# (point, edge) pairs evaluated at once by `Polygon.contains` (and (row, edge) pairs by
# `Polygon.cells_inside`): ~20 temporaries of this many float64 values bound its working
# memory (about 40 MB).
_PAIR_CHUNK = 1 << 18
_EPS = float(np.finfo(float).eps)


def _search(grid: np.ndarray, values: np.ndarray, side: str) -> np.ndarray:
    """``np.searchsorted(grid, values, side)`` for a non-decreasing, nearly uniform ``grid``
    (raster centres) and finite ``values``, without a binary search: numpy's costs ~90 ns per
    unsorted value in cache misses. The index is guessed from the spacing, then corrected
    until exact, so any sorted grid gives the same answer (uneven ones only take longer)."""
    n = grid.size
    if n < 2:
        return np.searchsorted(grid, values, side)  # type: ignore[call-overload]
    step = (grid[-1] - grid[0]) / (n - 1)
    if not step > 0:
        return np.searchsorted(grid, values, side)  # type: ignore[call-overload]
    guess = np.clip(np.ceil((values - grid[0]) / step), 0, n).astype(np.intp)

    # "left": the first index whose value is >= v; "right": the first one > v.
    def before(k: np.ndarray, v: np.ndarray) -> np.ndarray:  # grid[k] comes before v?
        return grid[k] < v if side == "left" else grid[k] <= v

    while True:
        down = (guess > 0) & ~before(np.maximum(guess - 1, 0), values)
        up = (guess < n) & before(np.minimum(guess, n - 1), values)
        if not (down.any() or up.any()):
            return guess
        guess = guess - down + up


def _pairs(first: np.ndarray, count: np.ndarray) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(item, offset) index pairs, ``offset`` running over ``first[item] .. + count[item]``,
    in chunks of at most ``_PAIR_CHUNK`` pairs (so memory stays bounded)."""
    count = np.maximum(count, 0)
    ends = np.cumsum(count)
    total = int(ends[-1]) if ends.size else 0
    for s0 in range(0, total, _PAIR_CHUNK):
        pair = np.arange(s0, min(total, s0 + _PAIR_CHUNK), dtype=np.int64)
        item = np.searchsorted(ends, pair, side="right")
        yield item, first[item] + (pair - (ends[item] - count[item]))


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

    def cells_inside(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """``(len(ys), len(xs))`` mask of the raster centres ``(xs[j], ys[i])`` inside; the
        same as `contains` on those points."""
        col = (xs >= self.x[0]) & (xs <= self.x[1])
        row = (ys >= self.y[0]) & (ys <= self.y[1])
        return row[:, None] & col[None, :]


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

    def cells_inside(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """``(len(ys), len(xs))`` mask of the raster centres ``(xs[j], ys[i])`` inside (or on)
        the polygon, for non-decreasing ``xs`` and ``ys``: exactly `contains` on those points.

        Scanline fill: the edges straddling a row's centre line cross it at ``x_cross`` (the
        same expression as `contains`), and a centre is inside when an odd number of
        crossings lies to its right, counted for a whole row at once by a reversed cumulative
        sum over the columns. Cells on an edge (within `contains`'s slack) can only lie in a
        narrow band around each edge-row crossing, or along a near-horizontal edge; only the
        cells of that band are given the exact on-edge test. The work is proportional to the
        (row, edge) pairs the polygon's edges span plus the cells of those bands.
        """
        xs = np.asarray(xs, dtype=float).ravel()
        ys = np.asarray(ys, dtype=float).ravel()
        out = np.zeros((ys.size, xs.size), dtype=bool)
        v = np.asarray(self.vertices, dtype=float)
        w = np.roll(v, -1, axis=0)
        ax, ay, bx, by = v[:, 0], v[:, 1], w[:, 0], w[:, 1]
        # Outside the box `contains` answers "outside" (see there): only its cells matter.
        margin = 1e-9 * (1.0 + float(np.abs(v).max()))
        lo, hi = v.min(axis=0) - margin, v.max(axis=0) + margin
        c0, c1 = np.searchsorted(xs, lo[0], "left"), np.searchsorted(xs, hi[0], "right")
        r0, r1 = np.searchsorted(ys, lo[1], "left"), np.searchsorted(ys, hi[1], "right")
        if c0 >= c1 or r0 >= r1:
            return out
        cx, cy = xs[c0:c1], ys[r0:r1]
        ncol = cx.size
        # Every (edge, row) pair within the edge's y range plus `contains`'s on-edge slack:
        # a superset of the straddling pairs, min(ay, by) <= cy < max(ay, by).
        first = np.searchsorted(cy, np.minimum(ay, by) - 1e-12, "left")
        stop = np.searchsorted(cy, np.maximum(ay, by) + 1e-12, "right")
        reach = np.maximum(np.abs(ax), np.abs(bx)) + 1.0
        hits = np.zeros(cy.size * (ncol + 1), dtype=np.int64)
        on_edge: list[tuple[np.ndarray, np.ndarray]] = []
        for e, r in _pairs(first, stop - first):
            py = cy[r]
            eax, eay, ebx, eby = ax[e], ay[e], bx[e], by[e]
            dx, dy = ebx - eax, eby - eay
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = eax + (py - eay) * dx / dy  # `contains`'s expression
            straddles = (eay > py) != (eby > py)
            # A crossing right of the centres cx[:k] (those with cx < x_cross) counts for them.
            k = _search(cx, x_cross[straddles], "left")
            hits += np.bincount(r[straddles] * (ncol + 1) + k, minlength=hits.size)
            # On-edge candidates: within the edge's x range and a band around the crossing
            # that bounds the collinearity tolerance (widened for rounding); a horizontal
            # edge's band is its whole x range.
            scale = np.hypot(dx, dy) + 1e-300
            slack = 2e-9 * (reach[e] + np.abs(py)) * scale
            flat = dy == 0
            with np.errstate(divide="ignore", invalid="ignore"):
                half = np.where(flat, np.inf, slack / np.abs(dy) + 1e-12 * reach[e])
                centre = np.where(flat, 0.0, x_cross)
            # fmax/fmin: an inf - inf band (a nearly horizontal edge) falls back to the box.
            x_lo = np.fmax(np.minimum(eax, ebx) - 1e-12, centre - half)
            x_hi = np.fmin(np.maximum(eax, ebx) + 1e-12, centre + half)
            j0 = _search(cx, x_lo, "left")
            j1 = _search(cx, x_hi, "right")
            for q, j in _pairs(j0, j1 - j0):
                px, qy = cx[j], py[q]
                qax, qay, qbx, qby = eax[q], eay[q], ebx[q], eby[q]
                cross = (qbx - qax) * (qy - qay) - (qby - qay) * (px - qax)
                on_line = np.abs(cross) / scale[q] <= 1e-9 * (1.0 + np.abs(px) + np.abs(qy))
                in_box = (
                    (px >= np.minimum(qax, qbx) - 1e-12)
                    & (px <= np.maximum(qax, qbx) + 1e-12)
                    & (qy >= np.minimum(qay, qby) - 1e-12)
                    & (qy <= np.maximum(qay, qby) + 1e-12)
                )
                hit = on_line & in_box
                on_edge.append((r[q[hit]], j[hit]))
        right = np.cumsum(hits.reshape(cy.size, ncol + 1)[:, ::-1], axis=1)[:, ::-1]
        inside = right[:, 1:] % 2 == 1
        for rows, cols in on_edge:
            inside[rows, cols] = True
        out[r0:r1, c0:c1] = inside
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
            raise PlanningError(
                "a cell mask needs a 2-D raster and a positive cell size", ("obstacles",)
            )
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

    def cells_inside(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """``(len(ys), len(xs))`` mask of the raster centres ``(xs[j], ys[i])`` in a blocked
        cell: the same as `contains` on them, one lookup per axis."""
        ny, nx = self.blocked.shape
        with np.errstate(invalid="ignore"):
            i = np.floor((np.asarray(xs, dtype=float) - self.origin[0]) / self.cell_size)
            j = np.floor((np.asarray(ys, dtype=float) - self.origin[1]) / self.cell_size)
        ok_i, ok_j = (i >= 0) & (i < nx), (j >= 0) & (j < ny)
        out = np.zeros((np.size(ys), np.size(xs)), dtype=bool)
        out[np.ix_(ok_j, ok_i)] = self.blocked[
            np.ix_(j[ok_j].astype(np.intp), i[ok_i].astype(np.intp))
        ]
        return out


Obstacle = Rectangle | Polygon | CellMask


def inside_any(obstacles: tuple[Obstacle, ...], xy: np.ndarray) -> np.ndarray:
    """Mask of the ``(k, 2)`` points inside at least one obstacle."""
    p = np.asarray(xy, dtype=float).reshape(-1, 2)
    mask = np.zeros(p.shape[0], dtype=bool)
    for obstacle in obstacles:
        mask |= obstacle.contains(p)
    return mask


def blocked_cells(obstacles: tuple[Obstacle, ...], xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``(len(ys), len(xs))`` mask of the raster centres ``(xs[j], ys[i])`` inside at least
    one obstacle (``xs`` and ``ys`` non-decreasing); the same as `inside_any` on them."""
    mask = np.zeros((np.size(ys), np.size(xs)), dtype=bool)
    for obstacle in obstacles:
        mask |= obstacle.cells_inside(xs, ys)
    return mask
