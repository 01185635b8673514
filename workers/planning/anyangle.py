"""The default planner: an any-angle (Theta*-style) time-to-go search on the cell raster.

Why: a stencil restricts headings to 8/16/32 directions, so its travel times exceed the
continuous optimum by a fixed angular error that smaller cells do not shrink (4.6 % at
|w| = 0.54 v with 16 directions, and with |w| >= v it misses most of the reachable cone).
Here a cell's route to the target is a chain of straight segments between cell centres of
*any* direction: when the search (label-setting, like Dijkstra, on the reversed problem:
time to go to the target) relaxes a neighbour ``n`` of the settled cell ``u``, it first tries
the straight segment from ``n`` to ``u``'s own parent (the *grand-parent* rule of Theta*) and
falls back to ``n -> u`` only when that segment is blocked or infeasible. In a uniform current
without obstacles every cell then takes the target itself as parent: the exact straight-line
optimum, in any direction, and for |w| >= v exactly the directions inside the reachable cone.

What keeps it cheap, and accurate:

* **line of sight** in O(1) in open water: a 2-D prefix sum of blocked cells over the
  segment's cell bounding box; a box holding a blocked cell is halved (and its halves tested
  alike) until a few cells wide, and only there are the closed squares the segment touches
  walked (a segment through a corner touches both side cells, so no route cuts a corner);
* **segment time**: closed form in a uniform current; otherwise Gauss-Legendre quadrature of
  ``dt = ds / v_net`` (eq. 5 at each node, the current varying along the segment): the
  midpoint for a one-cell move and in the search (whose times only choose parents), two
  nodes for the refined legs. That is how the vehicle executes a segment (it steers by eq. 1
  to hold the straight course while the current changes), so a route's time is its execution
  time. In a linear field the course is feasible on the whole segment iff it is at both ends
  (``v_net`` is concave along it), which is checked exactly;
* **leg refinement**, for the legs the matrix needs (every source x target) and nothing else:
  the leg's chain of segments is cut into about four pieces and its waypoints moved across the
  path while that is faster and clear (``_refine``), so straight chords of a curved extremal
  bend (on the paper's field the grand-parent rule alone is up to 1 % slow, refined 0.03 %)
  and corners tighten towards the blocked cells' corners. ``route`` replays exactly this, so
  a matrix entry is its route's ``travel_time``;
* numba-compiled kernels (``cache=True``, see ``jit``) with an indexed binary heap that
  keeps each key beside its vertex (a comparison reads one array, not two), and the small
  current and line-of-sight helpers compiled into their callers (a numba call passing
  arrays costs more than their arithmetic); the same results bit for bit.

The result has the stencil planner's shape (``TargetFields``: a time per free cell and the
cell to head for next, ``-1`` = straight onto the target), so routes, caching, fan-out chunks
and re-plans are unchanged. The exact target point is the search's root: cells of its 3 x 3
block that see it start with the straight segment onto it, and the grand-parent rule extends
that segment to any cell that sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.jit import njit
from driftfleet.workers.planning.fields import GridField, LinearField, UniformField
from driftfleet.workers.planning.grid import CellGrid, OnCellGrid, PlanningSpec, rasterise
from driftfleet.workers.planning.parallel import run_pieces

#: Cell-size units within which a segment grazing a square counts as touching it (as the
#: stencil planner's ``TOUCH_TOLERANCE``): through a shared corner it touches both side cells.
TOUCH = 1e-9
#: Segments up to this many cells long are timed at their midpoint, longer ones at 2 nodes.
MIDPOINT_CELLS = 1.5

#: Leg refinement: segments are cut into pieces of about 1/REFINE_PIECES of the leg (at least
#: REFINE_CELLS cells), and waypoints moved in REFINE_SWEEPS sweeps, with steps starting at
#: REFINE_STEP of a piece and halving.
REFINE_PIECES = 4.0
REFINE_CELLS = 4.0
REFINE_SWEEPS = 8
REFINE_STEP = 0.25
#: A sweep that shortens the leg by less than this fraction ends the refinement.
REFINE_TOLERANCE = 1e-6

#: Quadrature nodes of the search's segment times: its times only choose parents, every leg
#: is timed again, with 2 nodes, when it is refined.
SEARCH_NODES = 1

_GL_NODES = (0.5 - 0.5 / math.sqrt(3.0), 0.5 + 0.5 / math.sqrt(3.0))
_GL_WEIGHTS = (0.5, 0.5)
_UNIFORM, _LINEAR, _GRID = 0, 1, 2


@dataclass(frozen=True, eq=False)
class AnyAngleGrid(OnCellGrid):
    """The raster of one ``PlanningSpec`` prepared for vehicles of one water ``speed``.

    Attributes
    ----------
    spec : PlanningSpec
    speed : float
    grid : CellGrid
    blocked_sum : ndarray of int32, shape (ny + 1, nx + 1)
        2-D prefix sum of blocked cells (the O(1) line-of-sight test).
    """

    spec: PlanningSpec
    speed: float
    grid: CellGrid
    blocked_sum: np.ndarray


def _field_args(spec: PlanningSpec) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    f = spec.field
    prm = np.zeros(6)
    dummy = np.zeros((2, 2))
    if isinstance(f, UniformField):
        prm[:2] = f.velocity
        return _UNIFORM, prm, dummy, dummy
    if isinstance(f, LinearField):
        (a, b), (c, d) = f.gradient
        prm[:] = (a, b, c, d, f.offset[0], f.offset[1])
        return _LINEAR, prm, dummy, dummy
    assert isinstance(f, GridField)
    prm[:3] = (f.origin[0], f.origin[1], f.spacing)
    return _GRID, prm, np.ascontiguousarray(f.u), np.ascontiguousarray(f.v)


def build_anyangle(spec: PlanningSpec, speed: float, grid: CellGrid | None = None) -> AnyAngleGrid:
    """Prepare ``spec`` for the any-angle search at water speed ``speed`` (reuses ``grid``).

    Raises
    ------
    PlanningError
        If ``speed`` is not positive (path ``("vehicles",)``), the raster is too large (path
        ``("grid", "cell_size")``) or a ``GridField`` does not cover the region (path
        ``("field",)``).
    """
    speed = float(speed)
    if not np.isfinite(speed) or speed <= 0:
        raise PlanningError(f"vehicle speed must be positive, got {speed}", ("vehicles",))
    grid = grid if grid is not None else rasterise(spec)
    r = spec.region
    # Every segment lies in the (convex) region, so a field covering its corners covers all.
    spec.field.sample(
        np.array([[r.x_min, r.y_min], [r.x_max, r.y_max], [r.x_min, r.y_max], [r.x_max, r.y_min]])
    )
    ny, nx = grid.shape
    csum = np.zeros((ny + 1, nx + 1), dtype=np.int32)
    csum[1:, 1:] = np.cumsum(np.cumsum(grid.blocked, axis=0, dtype=np.int32), axis=1)
    csum.setflags(write=False)
    return AnyAngleGrid(spec, speed, grid, csum)


# --- kernels ---------------------------------------------------------------------------------


@njit(inline="always")
def _current(kind, prm, uu, vv, x, y):
    if kind == _UNIFORM:
        return prm[0], prm[1]
    if kind == _LINEAR:
        return prm[0] * x + prm[1] * y + prm[4], prm[2] * x + prm[3] * y + prm[5]
    ny, nx = uu.shape
    fx = min(max((x - prm[0]) / prm[2], 0.0), nx - 1.0)
    fy = min(max((y - prm[1]) / prm[2], 0.0), ny - 1.0)
    i0 = min(int(math.floor(fx)), nx - 2)
    j0 = min(int(math.floor(fy)), ny - 2)
    tx = fx - i0
    ty = fy - j0
    u = (1 - ty) * ((1 - tx) * uu[j0, i0] + tx * uu[j0, i0 + 1]) + ty * (
        (1 - tx) * uu[j0 + 1, i0] + tx * uu[j0 + 1, i0 + 1]
    )
    v = (1 - ty) * ((1 - tx) * vv[j0, i0] + tx * vv[j0, i0 + 1]) + ty * (
        (1 - tx) * vv[j0 + 1, i0] + tx * vv[j0 + 1, i0 + 1]
    )
    return u, v


@njit(inline="always")
def _vnet(wx, wy, ux, uy, speed):
    """Eq. (5), larger root; 0 where the course is infeasible (as ``kinematics.net_speed``)."""
    across = wx * uy - wy * ux
    disc = speed * speed - across * across
    if disc < 0.0:
        return 0.0
    s = wx * ux + wy * uy + math.sqrt(disc)
    return s if s > 0.0 else 0.0


@njit(inline="always")
def _feasible(wx, wy, ux, uy, speed):
    """``_vnet(...) > 0`` without the square root."""
    across = wx * uy - wy * ux
    disc = speed * speed - across * across
    if disc < 0.0:
        return False
    along = wx * ux + wy * uy
    return along > 0.0 or along * along < disc


@njit(cache=True)
def _segment_time(px, py, qx, qy, kind, prm, uu, vv, speed, cell, nodes):
    """Time (s) to hold the straight course ``p -> q``; ``inf`` where it is infeasible.
    ``nodes``: 2 (Gauss-Legendre) or 1 (midpoint) for segments longer than MIDPOINT_CELLS.

    Callers pass ``nodes`` as an ``np.int64``, never a bare literal:
    numba would compile one copy of this function per literal value (and one for an omitted
    default), for nothing but compile time."""
    dx = qx - px
    dy = qy - py
    length = math.sqrt(dx * dx + dy * dy)
    if length == 0.0:
        return 0.0
    ux = dx / length
    uy = dy / length
    if kind == _UNIFORM:
        s = _vnet(prm[0], prm[1], ux, uy, speed)
        return length / s if s > 0.0 else np.inf
    # The samples, in order: a short segment its midpoint; a long one its two ends first
    # (for a linear field, feasibility there is feasibility on the whole segment), then its
    # midpoint (``nodes`` 1) or its two Gauss-Legendre nodes. One call site of the inlined
    # ``_current``: each site is a copy of its code to compile.
    short = length <= MIDPOINT_CELLS * cell
    count = 1 if short else (3 if nodes == 1 else 4)
    total = 0.0
    for k in range(count):
        if short or (k == 2 and nodes == 1):
            x = px + 0.5 * dx
            y = py + 0.5 * dy
        elif k == 0:
            x = px
            y = py
        elif k == 1:
            x = qx
            y = qy
        else:
            t = _GL_NODES[k - 2]
            x = px + t * dx
            y = py + t * dy
        wx, wy = _current(kind, prm, uu, vv, x, y)
        if k < 2 and not short:
            if not _feasible(wx, wy, ux, uy, speed):
                return np.inf
            continue
        s = _vnet(wx, wy, ux, uy, speed)
        if count != 4:
            return length / s if s > 0.0 else np.inf
        if s <= 0.0:
            return np.inf
        total += _GL_WEIGHTS[k - 2] / s
    return length * total


@njit(inline="always")
def _box_blocked(ax, ay, bx, by, tol, csum, nx, ny):
    """Blocked cells in the cell bounding box of a segment (cell units), and the box."""
    x0 = max(int(math.floor(min(ax, bx) - tol)), 0)
    x1 = min(int(math.floor(max(ax, bx) + tol)), nx - 1)
    y0 = max(int(math.floor(min(ay, by) - tol)), 0)
    y1 = min(int(math.floor(max(ay, by) + tol)), ny - 1)
    if x0 > x1 or y0 > y1:
        return 0, x0, x1, y0, y1
    count = csum[y1 + 1, x1 + 1] - csum[y0, x1 + 1] - csum[y1 + 1, x0] + csum[y0, x0]
    return count, x0, x1, y0, y1


@njit(cache=True)
def _clear(px, py, qx, qy, blocked, csum, ox, oy, cell, stack):
    """Whether the segment ``p -> q`` touches no blocked closed square of the raster.

    The prefix sum answers for the whole box at once; a box holding a blocked cell is halved
    (its halves' boxes are tested the same way) until it is a few cells wide, and only there
    are the touched squares walked, column by column. ``stack`` is scratch space, (64, 2).
    """
    ny, nx = blocked.shape
    ax = (px - ox) / cell
    ay = (py - oy) / cell
    dx = (qx - ox) / cell - ax
    dy = (qy - oy) / cell - ay
    tol = TOUCH * (1.0 + max(max(abs(ax), abs(ax + dx)), max(abs(ay), abs(ay + dy))))
    stack[0, 0] = 0.0
    stack[0, 1] = 1.0
    top = 1
    while top > 0:
        top -= 1
        t0 = stack[top, 0]
        t1 = stack[top, 1]
        count, x0, x1, y0, y1 = _box_blocked(
            ax + t0 * dx, ay + t0 * dy, ax + t1 * dx, ay + t1 * dy, tol, csum, nx, ny
        )
        if count == 0:
            continue
        if (x1 - x0 > 3 or y1 - y0 > 3) and top < 62:
            mid = 0.5 * (t0 + t1)
            stack[top, 0] = t0
            stack[top, 1] = mid
            stack[top + 1, 0] = mid
            stack[top + 1, 1] = t1
            top += 2
            continue
        for ix in range(x0, x1 + 1):
            t_lo = t0
            t_hi = t1
            if abs(dx) > 1e-15:
                ta = (ix - tol - ax) / dx
                tb = (ix + 1 + tol - ax) / dx
                t_lo = max(t0, min(ta, tb))
                t_hi = min(t1, max(ta, tb))
                if t_lo > t_hi:
                    continue
            ya = ay + t_lo * dy
            yb = ay + t_hi * dy
            r0 = max(int(math.floor(min(ya, yb) - tol)), y0)
            r1 = min(int(math.floor(max(ya, yb) + tol)), y1)
            for iy in range(r0, r1 + 1):
                if blocked[iy, ix]:
                    return False
    return True


@njit
def _ksift_up(heap, hkey, pos, i, k):
    """Put vertex ``heap[i]`` with key ``k`` in place above ``i``. The keys live in the heap
    beside the vertices (``hkey``), so a comparison reads no third array."""
    v = heap[i]
    while i > 0:
        p = (i - 1) >> 1
        if hkey[p] <= k:
            break
        heap[i] = heap[p]
        hkey[i] = hkey[p]
        pos[heap[i]] = i
        i = p
    heap[i] = v
    hkey[i] = k
    pos[v] = i


@njit
def _kpop(heap, hkey, pos, size):
    top = heap[0]
    pos[top] = -1
    size -= 1
    if size > 0:
        v = heap[size]
        k = hkey[size]
        i = 0
        while True:
            c = 2 * i + 1
            if c >= size:
                break
            if c + 1 < size and hkey[c + 1] < hkey[c]:
                c += 1
            if hkey[c] >= k:
                break
            heap[i] = heap[c]
            hkey[i] = hkey[c]
            pos[heap[i]] = i
            i = c
        heap[i] = v
        hkey[i] = k
        pos[v] = i
    return top, size


_DX = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
_DY = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)


@njit
def _search(
    tx,
    ty,
    index,
    vix,
    viy,
    blocked,
    csum,
    ox,
    oy,
    cell,
    kind,
    prm,
    uu,
    vv,
    speed,
    times,
    parent,
    heap,
    hkey,
    pos,
    closed,
    stack,
):
    """One target's field into ``times`` / ``parent`` (``parent`` -1: straight onto it)."""
    ny, nx = index.shape
    n = times.shape[0]
    for i in range(n):
        times[i] = np.inf
        parent[i] = -1
        pos[i] = -1
        closed[i] = False
    size = np.int64(0)  # not a literal 0: the heap helpers compile for int64 alone
    cx = min(max(int(math.floor((tx - ox) / cell)), 0), nx - 1)
    cy = min(max(int(math.floor((ty - oy) / cell)), 0), ny - 1)
    for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = index[jy, jx]
            if c < 0:
                continue
            px = ox + (jx + 0.5) * cell
            py = oy + (jy + 0.5) * cell
            if not _clear(px, py, tx, ty, blocked, csum, ox, oy, cell, stack):
                continue
            t = _segment_time(
                px, py, tx, ty, kind, prm, uu, vv, speed, cell, np.int64(SEARCH_NODES)
            )
            if t < times[c]:
                times[c] = t
                heap[size] = c
                size += 1
                _ksift_up(heap, hkey, pos, size - 1, t)
    while size > 0:
        u, size = _kpop(heap, hkey, pos, size)
        closed[u] = True
        ux = vix[u]
        uy = viy[u]
        ucx = ox + (ux + 0.5) * cell
        ucy = oy + (uy + 0.5) * cell
        tu = times[u]
        g = parent[u]
        if g >= 0:
            gx = ox + (vix[g] + 0.5) * cell
            gy = oy + (viy[g] + 0.5) * cell
            tg = times[g]
        else:
            gx = tx
            gy = ty
            tg = 0.0
        for k in range(8):
            jx = ux + _DX[k]
            jy = uy + _DY[k]
            if jx < 0 or jx >= nx or jy < 0 or jy >= ny:
                continue
            nb = index[jy, jx]
            if nb < 0 or closed[nb]:
                continue
            if parent[nb] == g and times[nb] < np.inf:
                continue  # already offered this very segment by another neighbour of g
            px = ox + (jx + 0.5) * cell
            py = oy + (jy + 0.5) * cell
            best = np.inf
            via = -1
            # The grand-parent rule: straight on to u's parent when it is in sight. (In a
            # varying current bending at u could be faster: the leg refinement sees to that.)
            if _clear(px, py, gx, gy, blocked, csum, ox, oy, cell, stack):
                best = tg + _segment_time(
                    px, py, gx, gy, kind, prm, uu, vv, speed, cell, np.int64(SEARCH_NODES)
                )
                via = g
            if best == np.inf:
                if _DX[k] != 0 and _DY[k] != 0 and (blocked[uy, jx] or blocked[jy, ux]):
                    continue  # a diagonal past a blocked corner
                best = tu + _segment_time(
                    px, py, ucx, ucy, kind, prm, uu, vv, speed, cell, np.int64(SEARCH_NODES)
                )
                via = u
            if best < times[nb]:
                times[nb] = best
                parent[nb] = via
                if pos[nb] < 0:
                    heap[size] = nb
                    size += 1
                    _ksift_up(heap, hkey, pos, size - 1, best)
                else:
                    _ksift_up(heap, hkey, pos, np.int64(pos[nb]), best)


@njit(cache=True, nogil=True)
def _fields(
    points, index, vix, viy, blocked, csum, ox, oy, cell, kind, prm, uu, vv, speed, times, parent
):
    n = times.shape[1]
    heap = np.empty(n, dtype=np.int32)
    hkey = np.empty(n)
    pos = np.empty(n, dtype=np.int32)
    closed = np.empty(n, dtype=np.bool_)
    stack = np.empty((64, 2))
    for k in range(points.shape[0]):
        _search(
            points[k, 0],
            points[k, 1],
            index,
            vix,
            viy,
            blocked,
            csum,
            ox,
            oy,
            cell,
            kind,
            prm,
            uu,
            vv,
            speed,
            times[k],
            parent[k],
            heap,
            hkey,
            pos,
            closed,
            stack,
        )


@njit(cache=True)
def _start(
    px,
    py,
    b,
    targets,
    times,
    parent,
    index,
    vix,
    viy,
    blocked,
    csum,
    ox,
    oy,
    cell,
    kind,
    prm,
    uu,
    vv,
    speed,
    stack,
):
    """Best start of the leg from ``p`` to target ``b``: direct, or via a cell of p's 3 x 3
    block, or straight on to that cell's parent (the grand-parent rule at the start).
    Returns ``(time, first vertex or -1, time of the first segment, direct)``."""
    ny, nx = index.shape
    cx = min(max(int(math.floor((px - ox) / cell)), 0), nx - 1)
    cy = min(max(int(math.floor((py - oy) / cell)), 0), ny - 1)
    best = np.inf
    first = -1
    join = np.inf
    direct = False
    qx = targets[b, 0]
    qy = targets[b, 1]
    if _clear(px, py, qx, qy, blocked, csum, ox, oy, cell, stack):
        best = _segment_time(px, py, qx, qy, kind, prm, uu, vv, speed, cell, np.int64(SEARCH_NODES))
        join = best
        direct = best < np.inf
    for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = index[jy, jx]
            if c < 0 or times[b, c] == np.inf:
                continue
            g = parent[b, c]
            for cand in (g, c):
                if cand < 0:
                    continue  # the cell heads straight for the target: direct above
                gx = ox + (vix[cand] + 0.5) * cell
                gy = oy + (viy[cand] + 0.5) * cell
                if not _clear(px, py, gx, gy, blocked, csum, ox, oy, cell, stack):
                    continue
                j = _segment_time(
                    px, py, gx, gy, kind, prm, uu, vv, speed, cell, np.int64(SEARCH_NODES)
                )
                if j + times[b, cand] < best:
                    best = j + times[b, cand]
                    first = cand
                    join = j
                    direct = False
    return best, first, join, direct


@njit(cache=True)
def _polyline(px, py, qx, qy, first, parent_row, vix, viy, ox, oy, cell):
    """The leg's waypoints: start, the parent chain from ``first``, the target; every segment
    cut into equal parts of at most a ``REFINE_PIECES``-th of the leg (but at least
    ``REFINE_CELLS`` cells): room for the path to bend, as many waypoints at any cell size."""
    count = 2
    v = first
    while v >= 0:
        count += 1
        v = parent_row[v]
    corners = np.empty((count, 2))
    corners[0, 0] = px
    corners[0, 1] = py
    v = first
    k = 1
    while v >= 0:
        corners[k, 0] = ox + (vix[v] + 0.5) * cell
        corners[k, 1] = oy + (viy[v] + 0.5) * cell
        k += 1
        v = parent_row[v]
    corners[k, 0] = qx
    corners[k, 1] = qy
    lengths = np.empty(count - 1)
    for i in range(count - 1):
        lengths[i] = math.hypot(
            corners[i + 1, 0] - corners[i, 0], corners[i + 1, 1] - corners[i, 1]
        )
    total_length = 0.0  # a loop, as numpy's sum adds: one numpy kernel fewer to compile
    for i in range(count - 1):
        total_length += lengths[i]
    piece = max(REFINE_CELLS * cell, total_length / REFINE_PIECES)
    parts = np.empty(count - 1, dtype=np.int64)
    total = 1
    for i in range(count - 1):
        parts[i] = max(1, int(math.ceil(lengths[i] / piece)))
        total += parts[i]
    out = np.empty((total, 2))
    k = 0
    for i in range(count - 1):
        for j in range(parts[i]):
            f = j / parts[i]
            out[k, 0] = corners[i, 0] + f * (corners[i + 1, 0] - corners[i, 0])
            out[k, 1] = corners[i, 1] + f * (corners[i + 1, 1] - corners[i, 1])
            k += 1
    out[k, 0] = qx
    out[k, 1] = qy
    return out


@njit(inline="always")
def _pair_time(
    ax, ay, px, py, bx, by, blocked, csum, ox, oy, cell, kind, prm, uu, vv, speed, stack
):
    if not (
        _clear(ax, ay, px, py, blocked, csum, ox, oy, cell, stack)
        and _clear(px, py, bx, by, blocked, csum, ox, oy, cell, stack)
    ):
        return np.inf, np.inf
    return (
        _segment_time(ax, ay, px, py, kind, prm, uu, vv, speed, cell, np.int64(2)),
        _segment_time(px, py, bx, by, kind, prm, uu, vv, speed, cell, np.int64(2)),
    )


@njit(cache=True)
def _refine(pts, blocked, csum, ox, oy, cell, kind, prm, uu, vv, speed, stack):
    """Move the inner waypoints of ``pts`` (in place) across the path while that shortens
    the time, and return each segment's time.

    A sweep moves each waypoint along the normal of its neighbours' chord to the best of
    ``0, +-h`` and the vertex of the parabola through them (never to a blocked or slower
    place); ``h`` halves every sweep. So a chain of straight segments relaxes towards the
    curved extremal a varying current calls for, to second order in its segment length.
    """
    w = pts.shape[0]
    seg = np.empty(w - 1)
    for i in range(w - 1):
        seg[i] = _segment_time(
            pts[i, 0],
            pts[i, 1],
            pts[i + 1, 0],
            pts[i + 1, 1],
            kind,
            prm,
            uu,
            vv,
            speed,
            cell,
            np.int64(2),
        )
    if kind == _UNIFORM and w == 2:
        return seg  # one straight segment: the optimum in a uniform current
    h = 0.0
    for i in range(w - 1):
        h = max(h, math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]))
    h *= REFINE_STEP
    for _ in range(REFINE_SWEEPS):
        gained = 0.0
        for i in range(1, w - 1):
            ax, ay = pts[i - 1, 0], pts[i - 1, 1]
            bx, by = pts[i + 1, 0], pts[i + 1, 1]
            nx_ = ay - by
            ny_ = bx - ax
            norm = math.hypot(nx_, ny_)
            if norm == 0.0:
                continue
            nx_ /= norm
            ny_ /= norm
            px, py = pts[i, 0], pts[i, 1]
            f0 = seg[i - 1] + seg[i]
            best = f0
            step = 0.0
            b1 = seg[i - 1]
            b2 = seg[i]
            fp = 0.0
            fm = 0.0
            # The candidates in turn: +h, -h, then the vertex of the parabola through the
            # three times (when it curves up). One call site of the inlined ``_pair_time``.
            for c in range(3):
                if c == 0:
                    off = h
                elif c == 1:
                    off = -h
                else:
                    curv = fp - 2.0 * f0 + fm
                    if not (curv > 0.0 and np.isfinite(curv)):
                        break
                    off = 0.5 * h * (fm - fp) / curv
                    off = min(max(off, -2.0 * h), 2.0 * h)
                t1, t2 = _pair_time(
                    ax,
                    ay,
                    px + off * nx_,
                    py + off * ny_,
                    bx,
                    by,
                    blocked,
                    csum,
                    ox,
                    oy,
                    cell,
                    kind,
                    prm,
                    uu,
                    vv,
                    speed,
                    stack,
                )
                if c == 0:
                    fp = t1 + t2
                elif c == 1:
                    fm = t1 + t2
                if t1 + t2 < best:
                    best, step, b1, b2 = t1 + t2, off, t1, t2
            if step != 0.0:
                pts[i, 0] = px + step * nx_
                pts[i, 1] = py + step * ny_
                seg[i - 1] = b1
                seg[i] = b2
                gained += f0 - best
        total = 0.0
        for i in range(w - 1):
            total += seg[i]
        if gained <= REFINE_TOLERANCE * total and h <= 0.25 * cell:
            break  # converged: smaller steps would change the time by less than that
        h *= 0.5
    return seg


@njit(cache=True)
def _chain(
    px,
    py,
    b,
    roots,
    times,
    parent,
    index,
    vix,
    viy,
    blocked,
    csum,
    ox,
    oy,
    cell,
    kind,
    sprm,
    suu,
    svv,
    prm,
    uu,
    vv,
    speed,
    reverse,
    stack,
):
    """One refined leg between the point ``p`` and root ``b`` of ``roots``' fields, searched
    in the current ``sprm/suu/svv``: the start join (``_start``) and the parent chain
    (``_polyline``) from ``p`` to the root, turned round when ``reverse`` (a forward field:
    the leg runs from the root to ``p``), then refined (``_refine``) in the true current
    ``prm/uu/vv``. Waypoints, segment times (empty arrays when unreachable) and the start
    join's first vertex, first-segment time and whether it is a direct move.

    The matrix (``_legs``) and the routes (called from Python) run this one kernel, so a
    route is exactly what its matrix entry timed, and numba compiles it once."""
    best, first, join, direct = _start(
        px,
        py,
        b,
        roots,
        times,
        parent,
        index,
        vix,
        viy,
        blocked,
        csum,
        ox,
        oy,
        cell,
        kind,
        sprm,
        suu,
        svv,
        speed,
        stack,
    )
    if not best < np.inf:
        return np.empty((0, 2)), np.empty(0), first, join, direct
    pts = _polyline(px, py, roots[b, 0], roots[b, 1], first, parent[b], vix, viy, ox, oy, cell)
    if reverse:
        back = np.empty_like(pts)
        for i in range(pts.shape[0]):
            back[i, 0] = pts[pts.shape[0] - 1 - i, 0]
            back[i, 1] = pts[pts.shape[0] - 1 - i, 1]
        pts = back
    if best == 0.0:
        seg = np.empty(pts.shape[0] - 1)
        seg[:] = 0.0
        return pts, seg, first, join, direct
    seg = _refine(pts, blocked, csum, ox, oy, cell, kind, prm, uu, vv, speed, stack)
    return pts, seg, first, join, direct


@njit(cache=True, nogil=True)
def _legs(
    points,
    roots,
    times,
    parent,
    index,
    vix,
    viy,
    blocked,
    csum,
    ox,
    oy,
    cell,
    kind,
    sprm,
    suu,
    svv,
    prm,
    uu,
    vv,
    speed,
    reverse,
    out_time,
    out_first,
    out_join,
    out_direct,
):
    """Every (point, root) leg's refined time (``_chain``; ``inf`` when unreachable) and its
    start join, into the ``(points, roots)`` outputs."""
    stack = np.empty((64, 2))
    for a in range(points.shape[0]):
        for b in range(roots.shape[0]):
            pts, seg, first, join, direct = _chain(
                points[a, 0],
                points[a, 1],
                b,
                roots,
                times,
                parent,
                index,
                vix,
                viy,
                blocked,
                csum,
                ox,
                oy,
                cell,
                kind,
                sprm,
                suu,
                svv,
                prm,
                uu,
                vv,
                speed,
                reverse,
                stack,
            )
            total = np.inf
            if pts.shape[0] > 0:
                total = 0.0
                for t in seg:
                    total += t
            out_time[a, b] = total
            out_first[a, b] = first
            out_join[a, b] = join
            out_direct[a, b] = direct


def _frozen(a: np.ndarray, dtype: type | None = None) -> np.ndarray:
    """A read-only C-contiguous view (copy if need be): numba compiles one specialisation per
    array type, writability included, so every kernel argument is passed read-only."""
    out = np.ascontiguousarray(a, dtype=dtype).view()
    out.setflags(write=False)
    return out


def _args(grid: AnyAngleGrid, reverse: bool = False) -> tuple:
    """The kernels' arguments; ``reverse``: in the reversed current, whose time-to-go search
    from a point ``p`` is the time from ``p`` in the true one (eq. 5 is symmetric under
    reversing both the current and the course)."""
    g = grid.grid
    kind, prm, u, v = _field_args(grid.spec)
    if reverse:
        if kind == _GRID:
            u, v = -u, -v
        else:
            prm = -prm  # uniform: the velocity; linear: gradient and offset
    return (
        _frozen(g.index),
        _frozen(g.ix, np.int64),
        _frozen(g.iy, np.int64),
        _frozen(g.blocked, np.uint8),
        _frozen(grid.blocked_sum),
        float(g.origin[0]),
        float(g.origin[1]),
        float(g.cell),
        kind,
        _frozen(prm),
        _frozen(u, np.float64),
        _frozen(v, np.float64),
        grid.speed,
    )


def _searches(
    grid: AnyAngleGrid, points: np.ndarray, reverse: bool, threads: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """``(times, parent)``, ``(k, n_free)``: one search per point, the points shared out
    over ``threads`` threads (each search writes its own rows: the same bits on any count)."""
    points = _frozen(np.reshape(points, (-1, 2)), np.float64)
    k, n = points.shape[0], grid.n_free
    times = np.empty((k, n))
    parent = np.empty((k, n), dtype=np.int32)
    args = _args(grid, reverse=reverse)

    def piece(lo: int, hi: int) -> None:
        _fields(points[lo:hi], *args, times[lo:hi], parent[lo:hi])

    # One search per piece: a search is milliseconds, the dispatch microseconds.
    run_pieces(k, piece, threads, per_thread=max(1, k))
    return times, parent


def field_arrays(
    grid: AnyAngleGrid, points: np.ndarray, threads: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(times, parent)`` of shape ``(k, n_free)`` for the ``(k, 2)`` target ``points``
    (on ``threads`` threads, see `parallel.get_threads`)."""
    return _searches(grid, points, False, threads)


def _to_args(grid: AnyAngleGrid) -> tuple:
    """The leg kernels' grid and current arguments for legs *to* the roots (time-to-go
    fields): searched and refined in the true current."""
    a = _args(grid)
    return (*a[:9], *a[9:12], *a[9:12], a[12])


def _out_args(grid: AnyAngleGrid) -> tuple:
    """The same for legs *from* the roots (forward fields, searched in the reversed current)."""
    true, back = _args(grid), _args(grid, reverse=True)
    return (*true[:9], *back[9:12], *true[9:12], grid.speed)


def _leg_table(
    args: tuple,
    times: np.ndarray,
    parent: np.ndarray,
    roots: np.ndarray,
    points: np.ndarray,
    reverse: bool,
    threads: int | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``_legs`` over ``points x roots``: ``(time, first, join, direct)``, each
    ``(len(points), len(roots))``, the points shared out over ``threads`` threads (each leg
    is refined alone: the same bits on any count)."""
    pts = _frozen(np.reshape(points, (-1, 2)), np.float64)
    rts = _frozen(np.reshape(roots, (-1, 2)), np.float64)
    s, k = pts.shape[0], rts.shape[0]
    out = (
        np.empty((s, k)),
        np.empty((s, k), dtype=np.int32),
        np.empty((s, k)),
        np.empty((s, k), dtype=np.bool_),
    )
    if s and k:
        ft, fp = _frozen(times, np.float64), _frozen(parent, np.int32)

        def piece(lo: int, hi: int) -> None:
            rows = tuple(o[lo:hi] for o in out)
            _legs(pts[lo:hi], rts, ft, fp, *args, reverse, *rows)

        # One point's legs per piece (milliseconds each): the threads finish together.
        run_pieces(s, piece, threads, per_thread=max(1, s))
    return out


def leg_arrays(
    grid: AnyAngleGrid,
    times: np.ndarray,
    parent: np.ndarray,
    targets: np.ndarray,
    sources: np.ndarray,
    threads: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(time, first_vertex, first_join, direct)``, each ``(s, k)``, of every leg from the
    ``sources`` to the targets whose fields are ``times`` / ``parent``; the sources shared
    out over ``threads`` threads."""
    return _leg_table(_to_args(grid), times, parent, targets, sources, False, threads)


def leg_route(
    grid: AnyAngleGrid,
    fields_times: np.ndarray,
    fields_parent: np.ndarray,
    targets: np.ndarray,
    target_index: int,
    start: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints ``(w, 2)`` and segment times ``(w - 1,)`` of the leg from ``start`` to
    target ``target_index``, the same computation as ``leg_arrays``; empty if unreachable."""
    tgt = _frozen(np.reshape(targets, (-1, 2)), np.float64)
    p = np.asarray(start, dtype=float).reshape(2)
    pts, seg, *_ = _chain(
        float(p[0]),
        float(p[1]),
        int(target_index),
        tgt,
        _frozen(fields_times, np.float64),
        _frozen(fields_parent, np.int32),
        *_to_args(grid),
        False,
        np.empty((64, 2)),
    )
    return pts, seg


def origin_field_arrays(
    grid: AnyAngleGrid, points: np.ndarray, threads: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``(times, parent)`` of shape ``(k, n_free)``: the time *from* each of the ``(k, 2)``
    ``points`` to every cell (one forward search each, run as the time-to-go search in the
    reversed current), and the cell to step back to on the way from the origin (-1: the
    origin itself); on ``threads`` threads."""
    return _searches(grid, points, True, threads)


def out_leg_arrays(
    grid: AnyAngleGrid,
    times: np.ndarray,
    parent: np.ndarray,
    origins: np.ndarray,
    targets: np.ndarray,
    threads: int | None = None,
) -> np.ndarray:
    """``(s, k)`` refined times of every leg from the ``s`` origins whose forward fields are
    ``times`` / ``parent`` to the ``(k, 2)`` ``targets``; ``inf`` where unreachable. The
    targets are shared out over ``threads`` threads (there are few origins per call)."""
    table = _leg_table(_out_args(grid), times, parent, origins, targets, True, threads)[0]
    return np.ascontiguousarray(table.T)


def out_leg_route(
    grid: AnyAngleGrid,
    times: np.ndarray,
    parent: np.ndarray,
    origins: np.ndarray,
    origin_index: int,
    end: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints and segment times of the leg from origin ``origin_index`` to ``end``, the
    same computation as ``out_leg_arrays``; empty if unreachable."""
    org = _frozen(np.reshape(origins, (-1, 2)), np.float64)
    q = np.asarray(end, dtype=float).reshape(2)
    pts, seg, *_ = _chain(
        float(q[0]),
        float(q[1]),
        int(origin_index),
        org,
        _frozen(times, np.float64),
        _frozen(parent, np.int32),
        *_out_args(grid),
        True,
        np.empty((64, 2)),
    )
    return pts, seg
