"""Planning in a current that changes in time: forward searches in time from a point at a
departure time, in both planners (DESIGN 2c "Time").

Why forward: in a time-varying field a leg's time depends on when it sets off, so the
time-to-go fields of the frozen planner (one backward search per target, reused by every
source) no longer apply: a backward search would need the *arrival* time. Here one search
from a source point departing at ``t0`` labels every free cell with its earliest *arrival*
time (absolute, seconds after the mission start), label-setting like Dijkstra; its lines
give the leg from that source to every target at that departure. The travel-time
functions the assignment needs are these lines at a few sampled departure times
(`pipeline.time_plan`), and every chosen leg is searched again at its real departure to
draw the route.

* **Segment times integrate the current in space and time.** A straight course ``p -> q``
  set off at ``t0`` is cut into pieces no longer than ``PIECE_CELLS`` cells and no longer
  in time than ``TIME_PIECE`` of the field's shortest time step; each piece is timed by
  eq. (5) at its midpoint, at the time the vehicle is there (one fixed-point step: the
  piece's time at its start's current, then at its midpoint's). In a uniform, steady
  current this is exact; elsewhere it is second-order in the piece.
* **Label-setting is exact for the discretisation when the legs are FIFO** (leaving later
  never arrives earlier). A vehicle that may hold station (current slower than it) makes
  every leg FIFO, since it could always wait and then follow the later plan; where the
  current is faster than the vehicle that can fail and the search is a heuristic (the
  README says so): it keeps the earliest arrival at each cell and may miss a later, faster
  passage.
* **Any-angle** (Theta*-style, as `anyangle`): relaxing a neighbour ``n`` of the settled
  cell ``u`` offers both the straight segment from ``u``'s parent (the grand-parent rule)
  and the move ``u -> n``, and keeps the earlier arrival: in a changing current a straight
  ground track is no longer always the fastest, so the bend is not only a fallback.
  **Stencil**: the stencil's moves between cell centres (``spec.stencil`` directions,
  the same move masks as `graph`: no move touches a blocked cell).
* The exact source and target points join the raster as in the any-angle planner: a
  straight clear segment to (from) a cell of their 3 x 3 block, or directly.

All kernels are numba-compiled (``cache=True``, ``nogil``), one search per thread.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.jit import njit
from driftfleet.workers.planning.anyangle import (
    _DX,
    _DY,
    _GRID,
    _LINEAR,
    _UNIFORM,
    REFINE_CELLS,
    REFINE_PIECES,
    REFINE_STEP,
    REFINE_SWEEPS,
    REFINE_TOLERANCE,
    _clear,
    _current,
    _kpop,
    _ksift_up,
    _vnet,
)
from driftfleet.workers.planning.fields import (
    GridField,
    LinearField,
    TimeVaryingField,
    UniformField,
)
from driftfleet.workers.planning.graph import StencilGraph, _move_masks
from driftfleet.workers.planning.parallel import run_pieces
from driftfleet.workers.planning.routes import Route, waypoint_route
from driftfleet.workers.planning.stencil import offsets

#: Longest piece (cells) of a segment timed at one midpoint.
PIECE_CELLS = 2.0
#: Longest piece in time, as a fraction of the field's shortest time step.
TIME_PIECE = 0.25
#: Most pieces per segment (long any-angle segments in slowly varying fields).
MAX_PIECES = 64
#: Pieces of a segment timed in the search, whose times choose parents (legs are timed again).
SEARCH_PIECES = 1


@dataclass(frozen=True)
class TimeArgs:
    """A `TimeVaryingField` laid out for the kernels: ``kind``, per-time parameters
    ``prm`` (K, 6), grids ``uu``/``vv`` (K, ny, nx) (1 x 1 placeholders for uniform and
    linear frames), the times ``ft`` (K,) and the longest piece in time ``dt`` (s)."""

    kind: int
    prm: np.ndarray
    uu: np.ndarray
    vv: np.ndarray
    ft: np.ndarray
    dt: float


def time_args(field: TimeVaryingField) -> TimeArgs:
    """The kernel layout of ``field`` (see `TimeArgs`)."""
    frames = field.frames
    k = len(frames)
    prm = np.zeros((k, 6))
    first = frames[0]
    if isinstance(first, GridField):
        kind = _GRID
        uu = np.stack([np.asarray(f.u, dtype=float) for f in frames])  # type: ignore[union-attr]
        vv = np.stack([np.asarray(f.v, dtype=float) for f in frames])  # type: ignore[union-attr]
        prm[:, :3] = (first.origin[0], first.origin[1], first.spacing)
    else:
        uu = np.zeros((k, 2, 2))
        vv = np.zeros((k, 2, 2))
        if isinstance(first, UniformField):
            kind = _UNIFORM
            for i, f in enumerate(frames):
                assert isinstance(f, UniformField)
                prm[i, :2] = f.velocity
        else:
            kind = _LINEAR
            for i, f in enumerate(frames):
                assert isinstance(f, LinearField)
                (a, b), (c, d) = f.gradient
                prm[i] = (a, b, c, d, f.offset[0], f.offset[1])
    ft = np.asarray(field.times, dtype=float)
    dt = TIME_PIECE * float(np.min(np.diff(ft)))
    return TimeArgs(kind, _ro(prm), _ro(uu), _ro(vv), _ro(ft), dt)


def _ro(a: np.ndarray, dtype: type | None = None) -> np.ndarray:
    out = np.ascontiguousarray(a, dtype=dtype).view()
    out.setflags(write=False)
    return out


# --- kernels ---------------------------------------------------------------------------------


@njit(inline="always")
def _bracket(ft, t):
    """``(k0, k1, w)``: the field at ``t`` is ``(1 - w) frame[k0] + w frame[k1]``."""
    last = ft.shape[0] - 1
    if t <= ft[0]:
        return 0, 0, 0.0
    if t >= ft[last]:
        return last, last, 0.0
    # Evenly spaced times (hourly data, a sampled tide): the interval at once.
    guess = min(int((t - ft[0]) / (ft[1] - ft[0])), last - 1)
    if ft[guess] <= t < ft[guess + 1]:
        return guess, guess + 1, (t - ft[guess]) / (ft[guess + 1] - ft[guess])
    lo = 0
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if ft[mid] <= t:
            lo = mid
        else:
            hi = mid
    return lo, hi, (t - ft[lo]) / (ft[hi] - ft[lo])


@njit(inline="always")
def _current_t(kind, prm, uu, vv, ft, x, y, t):
    """The current at ``(x, y)`` at time ``t``: linear in time between the frames around it.
    The frames are indexed in place (``anyangle._current``'s arithmetic on frame ``k``):
    taking ``prm[k]``, ``uu[k]`` as array views costs more than the interpolation."""
    k0, k1, w = _bracket(ft, t)
    if kind == _UNIFORM:
        ax, ay = prm[k0, 0], prm[k0, 1]
        if w == 0.0:
            return ax, ay
        bx, by = prm[k1, 0], prm[k1, 1]
    elif kind == _LINEAR:
        ax = prm[k0, 0] * x + prm[k0, 1] * y + prm[k0, 4]
        ay = prm[k0, 2] * x + prm[k0, 3] * y + prm[k0, 5]
        if w == 0.0:
            return ax, ay
        bx = prm[k1, 0] * x + prm[k1, 1] * y + prm[k1, 4]
        by = prm[k1, 2] * x + prm[k1, 3] * y + prm[k1, 5]
    else:
        ny, nx = uu.shape[1], uu.shape[2]
        fx = min(max((x - prm[k0, 0]) / prm[k0, 2], 0.0), nx - 1.0)
        fy = min(max((y - prm[k0, 1]) / prm[k0, 2], 0.0), ny - 1.0)
        i0 = min(int(math.floor(fx)), nx - 2)
        j0 = min(int(math.floor(fy)), ny - 2)
        tx = fx - i0
        ty = fy - j0
        # Both frames (they share one grid) through one call site of the inlined
        # ``_bilinear``: each site is a copy of its code to compile.
        ax = ay = bx = by = 0.0
        for m in range(2):
            u, v = _bilinear(uu, vv, k0 if m == 0 else k1, i0, j0, tx, ty)
            if m == 1:
                bx, by = u, v
            elif w == 0.0:
                return u, v
            else:
                ax, ay = u, v
    return (1.0 - w) * ax + w * bx, (1.0 - w) * ay + w * by


@njit(inline="always")
def _bilinear(uu, vv, k, i0, j0, tx, ty):
    u = (1 - ty) * ((1 - tx) * uu[k, j0, i0] + tx * uu[k, j0, i0 + 1]) + ty * (
        (1 - tx) * uu[k, j0 + 1, i0] + tx * uu[k, j0 + 1, i0 + 1]
    )
    v = (1 - ty) * ((1 - tx) * vv[k, j0, i0] + tx * vv[k, j0, i0 + 1]) + ty * (
        (1 - tx) * vv[k, j0 + 1, i0] + tx * vv[k, j0 + 1, i0 + 1]
    )
    return u, v


@njit
def _segment_time_t(px, py, qx, qy, t0, kind, prm, uu, vv, ft, dt, speed, cell, most):
    """Time (s) to hold the straight course ``p -> q`` setting off at ``t0``, in at most
    ``most`` pieces in time; ``inf`` where it is infeasible on some piece (module docstring).

    Unless ``most`` is 1, a first estimate of the time (the current at the midpoint at
    ``t0``) sets the number of pieces ``n``. The course is then timed in ``n`` equal pieces,
    each at its midpoint when the vehicle is there (one fixed-point step: the current at the
    piece's start time gives the time to its midpoint, the current then the piece's time).
    Every sample goes through one call of the inlined ``_current_t``: each call site is a
    copy of its code to compile.

    Callers pass ``most`` as an ``np.int64`` (`SEARCH_PIECES` or `MAX_PIECES`): numba would
    compile one copy of this function per literal value and one for an omitted default."""
    dx = qx - px
    dy = qy - py
    length = math.sqrt(dx * dx + dy * dy)
    if length == 0.0:
        return 0.0
    ux = dx / length
    uy = dy / length
    n = 1
    piece = length
    estimating = most != 1
    i = 0
    second = False  # the piece's second sample (at its midpoint time)
    t = t0
    h = 0.0
    while True:
        if estimating:
            x = px + 0.5 * dx
            y = py + 0.5 * dy
            at = t0
        else:
            f = (i + 0.5) / n
            x = px + f * dx
            y = py + f * dy
            at = t + 0.5 * h if second else t
        wx, wy = _current_t(kind, prm, uu, vv, ft, x, y, at)
        s = _vnet(wx, wy, ux, uy, speed)
        if estimating:
            estimate = length / s if s > 0.0 else length / speed
            if kind != _UNIFORM:
                n = max(n, int(math.ceil(length / (PIECE_CELLS * cell))))
            if t0 < ft[ft.shape[0] - 1] and dt > 0.0:
                n = max(n, int(math.ceil(estimate / dt)))
            n = min(n, most)
            piece = length / n
            estimating = False
            continue
        if s <= 0.0:
            return np.inf
        if not second:
            h = piece / s
            second = True
            continue
        t += piece / s
        second = False
        i += 1
        if i == n:
            return t - t0


@njit(cache=True)
def _max_current(kind, prm, uu, vv, shape, ox, oy, cell):
    """The largest current speed anywhere on the raster at any time (m/s): a convex
    combination in time and space of the frames' values never exceeds their largest."""
    best = 0.0
    if kind == _UNIFORM:
        for k in range(prm.shape[0]):
            best = max(best, math.hypot(prm[k, 0], prm[k, 1]))
        return best
    if kind == _LINEAR:
        ny, nx = shape
        for k in range(prm.shape[0]):
            for cx in (ox, ox + nx * cell):
                for cy in (oy, oy + ny * cell):
                    wx, wy = _current(kind, prm[k], uu[k], vv[k], cx, cy)
                    best = max(best, math.hypot(wx, wy))
        return best
    for k in range(uu.shape[0]):
        for j in range(uu.shape[1]):
            for i in range(uu.shape[2]):
                best = max(best, math.hypot(uu[k, j, i], vv[k, j, i]))
    return best


@njit
def _offer(nb, cand, via, arrive, parent, heap, hkey, pos, size):
    if cand < arrive[nb]:
        arrive[nb] = cand
        parent[nb] = via
        if pos[nb] < 0:
            heap[size] = nb
            size += 1
            _ksift_up(heap, hkey, pos, size - 1, cand)
        else:
            _ksift_up(heap, hkey, pos, np.int64(pos[nb]), cand)
    return size


@njit
def _search_t(
    px,
    py,
    t0,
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
    ft,
    dt,
    speed,
    mdx,
    mdy,
    allowed,
    anyangle,
    wmax,
    arrive,
    parent,
    heap,
    hkey,
    pos,
    closed,
    stack,
    need,
    wanted,
):
    """Earliest arrival (absolute s) at every free cell setting off from ``p`` at ``t0``,
    into ``arrive``; ``parent``: the vertex the arrival came straight from, -1 = ``p``.
    ``mdx``/``mdy``/``allowed``: the stencil's moves and their masks (stencil planner).
    The search stops once the ``wanted`` cells flagged in ``need`` are all settled (their
    labels and their parents' are final then, and nothing else is read)."""
    ny, nx = index.shape
    n = arrive.shape[0]
    for i in range(n):
        arrive[i] = np.inf
        parent[i] = -1
        pos[i] = -1
        closed[i] = False
    size = np.int64(0)  # not a literal 0: the heap helpers compile for int64 alone
    cx = min(max(int(math.floor((px - ox) / cell)), 0), nx - 1)
    cy = min(max(int(math.floor((py - oy) / cell)), 0), ny - 1)
    for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = index[jy, jx]
            if c < 0:
                continue
            qx = ox + (jx + 0.5) * cell
            qy = oy + (jy + 0.5) * cell
            if not _clear(px, py, qx, qy, blocked, csum, ox, oy, cell, stack):
                continue
            t = t0 + _segment_time_t(
                px, py, qx, qy, t0, kind, prm, uu, vv, ft, dt, speed, cell, np.int64(SEARCH_PIECES)
            )
            size = _offer(c, t, np.int32(-1), arrive, parent, heap, hkey, pos, size)
    moves = mdx.shape[0]
    left = wanted
    while size > 0:
        u, size = _kpop(heap, hkey, pos, size)
        closed[u] = True
        if need[u]:
            left -= 1
            if left == 0:
                return
        ux = vix[u]
        uy = viy[u]
        ucx = ox + (ux + 0.5) * cell
        ucy = oy + (uy + 0.5) * cell
        tu = arrive[u]
        g = parent[u]
        if g >= 0:
            gx = ox + (vix[g] + 0.5) * cell
            gy = oy + (viy[g] + 0.5) * cell
            tg = arrive[g]
        else:
            gx = px
            gy = py
            tg = t0
        for k in range(moves):
            if not anyangle and not allowed[k, u]:
                continue
            jx = ux + mdx[k]
            jy = uy + mdy[k]
            if jx < 0 or jx >= nx or jy < 0 or jy >= ny:
                continue
            nb = index[jy, jx]
            if nb < 0 or closed[nb]:
                continue
            qx = ox + (jx + 0.5) * cell
            qy = oy + (jy + 0.5) * cell
            if anyangle:
                # The grand-parent rule, and the bend at u: in a changing current a straight
                # course is not always the faster, so both are offered.
                # A candidate that cannot beat nb's label even at the fastest ground speed
                # any current allows (speed + wmax) is not timed: the same labels, cheaper.
                reach = tg + math.sqrt((qx - gx) ** 2 + (qy - gy) ** 2) / (
                    (speed + wmax) * (1.0 + 1e-12)
                )
                if (
                    (parent[nb] != g or arrive[nb] == np.inf)
                    and reach < arrive[nb]
                    and _clear(gx, gy, qx, qy, blocked, csum, ox, oy, cell, stack)
                ):
                    cand = tg + _segment_time_t(
                        gx,
                        gy,
                        qx,
                        qy,
                        tg,
                        kind,
                        prm,
                        uu,
                        vv,
                        ft,
                        dt,
                        speed,
                        cell,
                        np.int64(SEARCH_PIECES),
                    )
                    size = _offer(nb, cand, g, arrive, parent, heap, hkey, pos, size)
                if mdx[k] != 0 and mdy[k] != 0 and (blocked[uy, jx] or blocked[jy, ux]):
                    continue  # a diagonal past a blocked corner
            if (
                tu + math.sqrt((qx - ucx) ** 2 + (qy - ucy) ** 2) / ((speed + wmax) * (1.0 + 1e-12))
                >= arrive[nb]
            ):
                continue
            cand = tu + _segment_time_t(
                ucx,
                ucy,
                qx,
                qy,
                tu,
                kind,
                prm,
                uu,
                vv,
                ft,
                dt,
                speed,
                cell,
                np.int64(SEARCH_PIECES),
            )
            size = _offer(nb, cand, u, arrive, parent, heap, hkey, pos, size)


@njit
def _arrival_at(
    qx,
    qy,
    px,
    py,
    t0,
    arrive,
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
    ft,
    dt,
    speed,
    anyangle,
    stack,
):
    """Earliest arrival at the exact point ``q`` after a search from ``p`` at ``t0``:
    directly, from a cell of q's 3 x 3 block, or (any-angle) from that cell's parent.
    Returns ``(arrival, last vertex before q or -1 for p)``."""
    ny, nx = index.shape
    best = np.inf
    last = -2
    near = abs(qx - px) <= 2.0 * cell and abs(qy - py) <= 2.0 * cell
    if (anyangle or near) and _clear(px, py, qx, qy, blocked, csum, ox, oy, cell, stack):
        best = t0 + _segment_time_t(
            px, py, qx, qy, t0, kind, prm, uu, vv, ft, dt, speed, cell, np.int64(SEARCH_PIECES)
        )
        last = -1
    cx = min(max(int(math.floor((qx - ox) / cell)), 0), nx - 1)
    cy = min(max(int(math.floor((qy - oy) / cell)), 0), ny - 1)
    for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
        for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
            c = index[jy, jx]
            if c < 0 or arrive[c] == np.inf:
                continue
            g = parent[c]
            for step in range(2):
                cand = c if step == 0 else g
                if step == 1 and (not anyangle or g < 0):
                    continue
                sx = ox + (vix[cand] + 0.5) * cell
                sy = oy + (viy[cand] + 0.5) * cell
                ts = arrive[cand]
                if not _clear(sx, sy, qx, qy, blocked, csum, ox, oy, cell, stack):
                    continue
                t = ts + _segment_time_t(
                    sx,
                    sy,
                    qx,
                    qy,
                    ts,
                    kind,
                    prm,
                    uu,
                    vv,
                    ft,
                    dt,
                    speed,
                    cell,
                    np.int64(SEARCH_PIECES),
                )
                if t < best:
                    best = t
                    last = cand
    return best, last


@njit
def _chain_from(pts, eta, i0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack):
    """Arrival at the last waypoint when the vehicle is at waypoint ``i0`` at ``eta[i0]`` and
    holds each straight segment after it; ``eta`` is filled in from ``i0`` on. ``inf`` when a
    segment is blocked or infeasible, and then the last ETA too (callers read it)."""
    t = eta[i0]
    for i in range(i0, pts.shape[0] - 1):
        ax, ay, bx, by = pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1]
        if not _clear(ax, ay, bx, by, blocked, csum, ox, oy, cell, stack):
            eta[pts.shape[0] - 1] = np.inf
            return np.inf
        t += _segment_time_t(
            ax, ay, bx, by, t, kind, prm, uu, vv, ft, dt, speed, cell, np.int64(MAX_PIECES)
        )
        if t == np.inf:
            eta[pts.shape[0] - 1] = np.inf
            return np.inf
        eta[i + 1] = t
    return t


@njit
def _pair_t(
    ax, ay, px, py, bx, by, t, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack
):
    """Arrivals at ``p`` and at ``b`` leaving ``a`` at ``t`` over ``a -> p -> b``; inf when a
    segment is blocked or infeasible."""
    if not (
        _clear(ax, ay, px, py, blocked, csum, ox, oy, cell, stack)
        and _clear(px, py, bx, by, blocked, csum, ox, oy, cell, stack)
    ):
        return np.inf, np.inf
    at_p = t + _segment_time_t(
        ax, ay, px, py, t, kind, prm, uu, vv, ft, dt, speed, cell, np.int64(MAX_PIECES)
    )
    if at_p == np.inf:
        return np.inf, np.inf
    return at_p, at_p + _segment_time_t(
        px, py, bx, by, at_p, kind, prm, uu, vv, ft, dt, speed, cell, np.int64(MAX_PIECES)
    )


@njit
def _refine_t(pts, t0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack):
    """Move the inner waypoints of ``pts`` (in place) across the path while the arrival gets
    earlier, as `anyangle._refine` does for a frozen field, in time: a sweep moves each
    waypoint (normal to its neighbours' chord: ``0, +-h`` and the parabola's vertex) to
    where the vehicle reaches the *next* waypoint earliest, leaving the previous one when it
    now does; where the legs are FIFO an earlier arrival there is an earlier arrival at the
    end. ``h`` halves every sweep. Returns the arrival time at every waypoint."""
    w = pts.shape[0]
    eta = np.empty(w)
    eta[0] = t0
    best = _chain_from(
        pts, eta, 0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack
    )
    if best == np.inf:
        eta[w - 1] = np.inf  # a piece is infeasible: the leg as searched cannot be held
        return eta
    if w <= 2:
        return eta
    h = 0.0
    for i in range(w - 1):
        h = max(h, math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]))
    h *= REFINE_STEP
    for _ in range(REFINE_SWEEPS):
        start = best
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
            t = eta[i - 1]
            p0, f0 = _pair_t(
                ax,
                ay,
                px,
                py,
                bx,
                by,
                t,
                blocked,
                csum,
                ox,
                oy,
                cell,
                kind,
                prm,
                uu,
                vv,
                ft,
                dt,
                speed,
                stack,
            )
            pp, fp = _pair_t(
                ax,
                ay,
                px + h * nx_,
                py + h * ny_,
                bx,
                by,
                t,
                blocked,
                csum,
                ox,
                oy,
                cell,
                kind,
                prm,
                uu,
                vv,
                ft,
                dt,
                speed,
                stack,
            )
            pm, fm = _pair_t(
                ax,
                ay,
                px - h * nx_,
                py - h * ny_,
                bx,
                by,
                t,
                blocked,
                csum,
                ox,
                oy,
                cell,
                kind,
                prm,
                uu,
                vv,
                ft,
                dt,
                speed,
                stack,
            )
            chosen, at_p, at_b = 0.0, p0, f0
            if fp < at_b:
                chosen, at_p, at_b = h, pp, fp
            if fm < at_b:
                chosen, at_p, at_b = -h, pm, fm
            curv = fp - 2.0 * f0 + fm
            if curv > 0.0 and np.isfinite(curv):
                a = min(max(0.5 * h * (fm - fp) / curv, -2.0 * h), 2.0 * h)
                pa, fa = _pair_t(
                    ax,
                    ay,
                    px + a * nx_,
                    py + a * ny_,
                    bx,
                    by,
                    t,
                    blocked,
                    csum,
                    ox,
                    oy,
                    cell,
                    kind,
                    prm,
                    uu,
                    vv,
                    ft,
                    dt,
                    speed,
                    stack,
                )
                if fa < at_b:
                    chosen, at_p, at_b = a, pa, fa
            pts[i, 0] = px + chosen * nx_
            pts[i, 1] = py + chosen * ny_
            eta[i] = at_p
            eta[i + 1] = at_b
        best = _chain_from(
            pts, eta, 0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack
        )
        if best == np.inf:  # cannot happen where the legs are FIFO; keep what was found
            eta[w - 1] = np.inf
            return eta
        if start - best <= REFINE_TOLERANCE * (best - t0) and h <= 0.25 * cell:
            break
        h *= 0.5
    return eta


@njit
def _pieces(pts, cell):
    """The waypoints cut into equal parts of at most a REFINE_PIECES-th of the leg (at least
    REFINE_CELLS cells): room for the path to bend."""
    w = pts.shape[0]
    total = 0.0
    for i in range(w - 1):
        total += math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1])
    piece = max(REFINE_CELLS * cell, total / REFINE_PIECES)
    parts = np.empty(w - 1, dtype=np.int64)
    count = 1
    for i in range(w - 1):
        parts[i] = max(
            1,
            int(
                math.ceil(math.hypot(pts[i + 1, 0] - pts[i, 0], pts[i + 1, 1] - pts[i, 1]) / piece)
            ),
        )
        count += parts[i]
    out = np.empty((count, 2))
    k = 0
    for i in range(w - 1):
        for j in range(parts[i]):
            f = j / parts[i]
            out[k, 0] = pts[i, 0] + f * (pts[i + 1, 0] - pts[i, 0])
            out[k, 1] = pts[i, 1] + f * (pts[i + 1, 1] - pts[i, 1])
            k += 1
    out[k, 0] = pts[w - 1, 0]
    out[k, 1] = pts[w - 1, 1]
    return out


@njit
def _needed(points, index, n, ox, oy, cell):
    """The free cells (``n`` of them) of the 3 x 3 blocks of ``points`` (what `_arrival_at`
    reads), flagged, and how many there are: a search may stop once they are settled."""
    ny, nx = index.shape
    need = np.zeros(n, dtype=np.bool_)
    count = 0
    for k in range(points.shape[0]):
        cx = min(max(int(math.floor((points[k, 0] - ox) / cell)), 0), nx - 1)
        cy = min(max(int(math.floor((points[k, 1] - oy) / cell)), 0), ny - 1)
        for jy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for jx in range(max(cx - 1, 0), min(cx + 2, nx)):
                c = index[jy, jx]
                if c >= 0 and not need[c]:
                    need[c] = True
                    count += 1
    return need, count


@njit
def _scratch(n):
    """One search's working arrays over ``n`` free cells: labels, parents, the indexed heap
    (vertices and keys) and its positions, the settled flags, the line-of-sight stack."""
    return (
        np.empty(n),
        np.empty(n, dtype=np.int32),
        np.empty(n, dtype=np.int32),
        np.empty(n),
        np.empty(n, dtype=np.int32),
        np.empty(n, dtype=np.bool_),
        np.empty((64, 2)),
    )


@njit
def _leg_t(
    qx,
    qy,
    px,
    py,
    t0,
    arrive,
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
    ft,
    dt,
    speed,
    anyangle,
    stack,
):
    """The leg to ``q`` after a search from ``p`` at ``t0``: waypoints (w, 2) and their
    arrival times (absolute), timed piece by piece in time; any-angle legs refined
    (`_refine_t`). Empty when unreachable."""
    a, last = _arrival_at(
        qx,
        qy,
        px,
        py,
        t0,
        arrive,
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
        ft,
        dt,
        speed,
        anyangle,
        stack,
    )
    if a == np.inf:
        return np.empty((0, 2)), np.empty(0)
    count = 2
    v = last
    while v >= 0:
        count += 1
        v = parent[v]
    pts = np.empty((count, 2))
    pts[count - 1, 0] = qx
    pts[count - 1, 1] = qy
    v = last
    i = count - 2
    while v >= 0:
        pts[i, 0] = ox + (vix[v] + 0.5) * cell
        pts[i, 1] = oy + (viy[v] + 0.5) * cell
        i -= 1
        v = parent[v]
    pts[0, 0] = px
    pts[0, 1] = py
    if anyangle:
        pts = _pieces(pts, cell)
        eta = _refine_t(
            pts, t0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack
        )
    else:
        eta = np.empty(count)
        eta[0] = t0
        if (
            _chain_from(
                pts, eta, 0, blocked, csum, ox, oy, cell, kind, prm, uu, vv, ft, dt, speed, stack
            )
            == np.inf
        ):
            eta[count - 1] = np.inf
    if not np.isfinite(eta[-1]):
        return np.empty((0, 2)), np.empty(0)
    return pts, eta


@njit(cache=True, nogil=True)
def _lines_t(
    origins,
    departs,
    points,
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
    ft,
    dt,
    speed,
    mdx,
    mdy,
    allowed,
    anyangle,
    wmax,
    retimes,
    out,
):
    """``out[s, j, k]``: the time (s) from origin ``s`` to point ``k`` setting off at
    ``retimes[s, j]``, over the leg `_route_t` draws for a departure at ``departs[s]``
    (one search per origin): at that departure its own time, at the others the same
    waypoints flown then (`_chain_from`); ``inf`` where unreachable or not holdable."""
    arrive, parent, heap, hkey, pos, closed, stack = _scratch(vix.shape[0])
    need, wanted = _needed(points.copy(), index, vix.shape[0], ox, oy, cell)  # one signature
    lost = np.zeros(points.shape[0], dtype=np.bool_)
    for s in range(origins.shape[0]):
        px = origins[s, 0]
        py = origins[s, 1]
        t0 = departs[s]
        _search_t(
            px,
            py,
            t0,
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
            ft,
            dt,
            speed,
            mdx,
            mdy,
            allowed,
            anyangle,
            wmax,
            arrive,
            parent,
            heap,
            hkey,
            pos,
            closed,
            stack,
            need,
            wanted,
        )
        for k in range(points.shape[0]):
            qx = points[k, 0]
            qy = points[k, 1]
            lost[k] = False
            if qx == px and qy == py:
                out[s, :, k] = 0.0
                continue
            pts, eta = _leg_t(
                qx,
                qy,
                px,
                py,
                t0,
                arrive,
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
                ft,
                dt,
                speed,
                anyangle,
                stack,
            )
            lost[k] = eta.shape[0] == 0
            for j in range(retimes.shape[1]):
                t = retimes[s, j]
                if eta.shape[0] == 0:
                    out[s, j, k] = np.inf
                elif t == t0:
                    out[s, j, k] = eta[-1] - t0
                else:
                    again = np.empty(eta.shape[0])
                    again[0] = t
                    out[s, j, k] = (
                        _chain_from(
                            pts,
                            again,
                            0,
                            blocked,
                            csum,
                            ox,
                            oy,
                            cell,
                            kind,
                            prm,
                            uu,
                            vv,
                            ft,
                            dt,
                            speed,
                            stack,
                        )
                        - t
                    )
        anylost = False
        for k in range(points.shape[0]):
            anylost = anylost or lost[k]
        if not anylost:
            continue
        # A point no leg reached setting off at t0 (the current outran the vehicle then) may
        # be reached later: searched again at the departures after, in order, until a leg
        # is found; that leg is then flown at the later ones, as the others are, and searched
        # again only where it cannot be. (A leg found at t0 that the current outruns at
        # some t stays inf there: the functions bridge such samples.)
        late_pts = [np.empty((0, 2)) for _ in range(points.shape[0])]
        order = np.argsort(retimes[s])
        for jj in range(order.shape[0]):
            j = order[jj]
            t = retimes[s, j]
            if t == t0:
                continue
            again_needed = False
            for k in range(points.shape[0]):
                if not lost[k]:
                    continue
                if late_pts[k].shape[0]:
                    flown = np.empty(late_pts[k].shape[0])
                    flown[0] = t
                    v = _chain_from(
                        late_pts[k],
                        flown,
                        0,
                        blocked,
                        csum,
                        ox,
                        oy,
                        cell,
                        kind,
                        prm,
                        uu,
                        vv,
                        ft,
                        dt,
                        speed,
                        stack,
                    )
                    if v < np.inf:
                        out[s, j, k] = v - t
                        continue
                again_needed = True
            if not again_needed:
                continue
            _search_t(
                px,
                py,
                t,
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
                ft,
                dt,
                speed,
                mdx,
                mdy,
                allowed,
                anyangle,
                wmax,
                arrive,
                parent,
                heap,
                hkey,
                pos,
                closed,
                stack,
                need,
                wanted,
            )
            for k in range(points.shape[0]):
                if not lost[k] or out[s, j, k] != np.inf:
                    continue
                qx = points[k, 0]
                qy = points[k, 1]
                found, late = _leg_t(
                    qx,
                    qy,
                    px,
                    py,
                    t,
                    arrive,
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
                    ft,
                    dt,
                    speed,
                    anyangle,
                    stack,
                )
                if late.shape[0]:
                    out[s, j, k] = late[-1] - t
                    late_pts[k] = found


@njit(cache=True)
def _route_t(
    px,
    py,
    t0,
    qx,
    qy,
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
    ft,
    dt,
    speed,
    mdx,
    mdy,
    allowed,
    anyangle,
    wmax,
):
    """Waypoints (w, 2) and their arrival times (w,) (absolute) of the leg ``p -> q`` set
    off at ``t0``, the computation `_lines_t` times; empty when unreachable."""
    arrive, parent, heap, hkey, pos, closed, stack = _scratch(vix.shape[0])
    need, wanted = _needed(np.array([[qx, qy]]), index, vix.shape[0], ox, oy, cell)
    _search_t(
        px,
        py,
        t0,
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
        ft,
        dt,
        speed,
        mdx,
        mdy,
        allowed,
        anyangle,
        wmax,
        arrive,
        parent,
        heap,
        hkey,
        pos,
        closed,
        stack,
        need,
        wanted,
    )
    return _leg_t(
        qx,
        qy,
        px,
        py,
        t0,
        arrive,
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
        ft,
        dt,
        speed,
        anyangle,
        stack,
    )


# --- the planners' arguments -----------------------------------------------------------------


def _grid_args(planner: object) -> tuple:
    grid = planner.grid  # type: ignore[attr-defined]
    if isinstance(planner, StencilGraph):
        moves = offsets(planner.spec.stencil)
        masks = _move_masks(grid, planner.spec.stencil)
        allowed = np.stack([m[grid.iy, grid.ix] for m in masks]).astype(np.bool_)
        csum = np.zeros((grid.shape[0] + 1, grid.shape[1] + 1), dtype=np.int32)
        csum[1:, 1:] = np.cumsum(np.cumsum(grid.blocked, axis=0, dtype=np.int32), axis=1)
        mdx, mdy, anyangle = moves[:, 0], moves[:, 1], False
    else:
        csum = planner.blocked_sum  # type: ignore[attr-defined]
        allowed = np.ones((1, 1), dtype=np.bool_)
        mdx, mdy, anyangle = _DX, _DY, True
    return (
        _ro(grid.index),
        _ro(grid.ix, np.int64),
        _ro(grid.iy, np.int64),
        _ro(grid.blocked, np.uint8),
        _ro(csum, np.int32),
        float(grid.origin[0]),
        float(grid.origin[1]),
        float(grid.cell),
    ), (_ro(mdx, np.int64), _ro(mdy, np.int64), _ro(allowed, np.bool_), anyangle)


def _field_of(planner: object) -> TimeVaryingField:
    field = planner.spec.field  # type: ignore[attr-defined]
    if not isinstance(field, TimeVaryingField):
        raise TypeError("time searches need a TimeVaryingField")
    return field


def kernel_args(planner: object) -> tuple:
    """Everything the kernels take after the points, in their order (built once per call)."""
    geo, moves = _grid_args(planner)
    ta = time_args(_field_of(planner))
    speed = float(planner.speed)  # type: ignore[attr-defined]
    index, _, _, _, _, ox, oy, cell = geo
    # The fastest current anywhere at any time: the searches' bound on what a move can gain.
    wmax = float(_max_current(ta.kind, ta.prm, ta.uu, ta.vv, index.shape, ox, oy, cell))
    return (*geo, ta.kind, ta.prm, ta.uu, ta.vv, ta.ft, ta.dt, speed, *moves, wmax)


def lines_in_time(
    planner: object,
    origins: np.ndarray,
    departs: np.ndarray,
    points: np.ndarray,
    threads: int | None = None,
    args: tuple | None = None,
    retimes: np.ndarray | None = None,
) -> np.ndarray:
    """``(s, k)``: the time (s) of the leg from each origin, setting off at its ``departs``
    (seconds after the mission start), to each of the ``(k, 2)`` points; 0 from a point to
    itself, ``inf`` where unreachable. One search per origin, shared out over ``threads``.

    With ``retimes`` ``(s, J)``: ``(s, J, k)``, the legs searched at ``departs`` flown at
    each of those departures instead (the searched one gives its own time): the same
    routes, timed in the current of another hour."""
    org = _ro(np.reshape(origins, (-1, 2)), np.float64)
    dep = _ro(np.broadcast_to(np.asarray(departs, dtype=float), (org.shape[0],)), np.float64)
    pts = _ro(np.reshape(points, (-1, 2)), np.float64)
    again = dep[:, None] if retimes is None else np.asarray(retimes, dtype=float)
    again = _ro(np.broadcast_to(again, (org.shape[0], again.shape[-1])), np.float64)
    out = np.empty((org.shape[0], again.shape[1], pts.shape[0]))
    a = kernel_args(planner) if args is None else args
    if org.shape[0] and pts.shape[0]:

        def piece(lo: int, hi: int) -> None:
            _lines_t(org[lo:hi], dep[lo:hi], pts, *a, again[lo:hi], out[lo:hi])

        run_pieces(org.shape[0], piece, threads, per_thread=max(1, org.shape[0]))
    return out[:, 0] if retimes is None else out


def retimed_lines(
    planner: object,
    origins: np.ndarray,
    departs: np.ndarray,
    retimes: Sequence[Sequence[float]],
    points: np.ndarray,
    threads: int | None = None,
    args: tuple | None = None,
) -> list[np.ndarray]:
    """`lines_in_time` with ``retimes`` of any length per origin: ``(J_s, k)`` per origin,
    its legs searched at ``departs[s]`` and flown at each of ``retimes[s]``."""
    width = max((len(r) for r in retimes), default=0)
    if width == 0:
        return [np.empty((0, np.reshape(points, (-1, 2)).shape[0])) for _ in retimes]
    # A rectangle for the kernel: short rows repeat their last departure (cut off after).
    grid = np.array([list(r) + [r[-1]] * (width - len(r)) if r else [0.0] * width for r in retimes])
    out = lines_in_time(planner, origins, departs, points, threads, args, retimes=grid)
    return [out[s, : len(r)] for s, r in enumerate(retimes)]


def route_in_time(planner: object, start: np.ndarray, depart: float, end: np.ndarray) -> Route:
    """The leg ``start -> end`` set off at ``depart``, replayed in the moving field: a
    `routes.Route` whose ``eta`` counts from the departure and whose headings solve eq. (1)
    with the current where and when each segment starts.

    Raises
    ------
    PlanningError
        If ``end`` cannot be reached from ``start`` at that departure.
    """
    p = np.asarray(start, dtype=float).reshape(2)
    q = np.asarray(end, dtype=float).reshape(2)
    args = kernel_args(planner)
    pts, eta = _route_t(float(p[0]), float(p[1]), float(depart), float(q[0]), float(q[1]), *args)
    if pts.shape[0] == 0:
        raise PlanningError(
            f"no route from ({p[0]:g}, {p[1]:g}) to ({q[0]:g}, {q[1]:g}) departing at "
            f"{float(depart):g} s",
            ("targets",),
        )
    field = _field_of(planner)
    t0 = float(depart)

    def current(at: np.ndarray, etas: np.ndarray) -> np.ndarray:
        # Where and when each segment starts: the field at that point's own time.
        return np.vstack(
            [field.sample_at(at[i : i + 1], t0 + float(e)) for i, e in enumerate(etas)]
        )

    return waypoint_route(pts, eta - t0, float(planner.speed), current)  # type: ignore[attr-defined]
