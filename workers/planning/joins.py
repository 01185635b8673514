"""Joining exact positions to the cell graph, the same way at both ends of a leg.

Rule (one rule, used by ``target_fields``, ``times_from`` and ``route`` alike):

* **Leaving** a point ``s`` in cell ``c``: a straight move from ``s`` to the centre of ``c``
  or of any stencil neighbour ``c + o``, provided the segment touches no blocked cell and the
  current allows the course (eqs. 5-6). Then the graph.
* **Arriving** at a point ``t`` in cell ``c``: from the centre of ``c`` or of any cell
  ``c - o`` with a stencil move onto ``c``, a straight, clear, feasible move to ``t``.
* **Direct**: when ``t``'s cell is ``s``'s cell or one of its stencil neighbours, also the
  straight move ``s -> t`` (clear and feasible); a zero-length move takes zero time, which
  gives the exact zero diagonal.

The leg time is the minimum over all of these. Offering the neighbours, not only the own
cell, keeps a point joinable when a strong current makes the move to its own centre
infeasible, and it never hurts: the minimum can only improve. Every join move is timed by
``kinematics.move_times`` like any edge, so routes rebuilt from the choice reproduce the
matrix entry.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.planning.graph import StencilGraph
from driftfleet.workers.planning.kinematics import move_times
from driftfleet.workers.planning.stencil import offsets, segment_hits


def segments_clear(graph: StencilGraph, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Mask of segments ``start[i] -> end[i]`` that touch only free cells of the raster."""
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    if start.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    grid = graph.grid
    ix, iy, hit = segment_hits(start, end, grid.origin, grid.cell)
    ny, nx = grid.shape
    on_raster = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    # Off-raster cells can only be *touched* (the raster covers the closed region, which is
    # convex), e.g. by a point on the region's edge, so they do not obstruct.
    blocked = on_raster & (grid.lookup(ix, iy) < 0)
    return ~np.any(hit & blocked, axis=1)


def _candidates(graph: StencilGraph, points: np.ndarray, sign: int) -> np.ndarray:
    """Candidate vertices ``(k, 1 + stencil)``: own cell, then ``cell + sign * o``."""
    ix, iy = graph.grid.cell_of(points)
    moves = np.vstack([np.zeros((1, 2), dtype=np.intp), sign * offsets(graph.spec.stencil)])
    cx = ix[:, None] + moves[None, :, 0]
    cy = iy[:, None] + moves[None, :, 1]
    return graph.grid.lookup(cx, cy)


def _join(graph: StencilGraph, points: np.ndarray, leaving: bool) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    cand = _candidates(graph, points, +1 if leaving else -1)
    k, j = cand.shape
    times = np.full((k, j), np.inf)
    valid = cand >= 0
    if np.any(valid):
        pts = np.broadcast_to(points[:, None, :], (k, j, 2))[valid]
        centres = graph.centres[cand[valid]]
        start, end = (pts, centres) if leaving else (centres, pts)
        t = move_times(start, end, graph.spec.field, graph.speed)
        t[~segments_clear(graph, start, end)] = np.inf
        times[valid] = t
    cand = np.where(np.isfinite(times), cand, -1).astype(np.int32)
    return cand, times


def start_joins(graph: StencilGraph, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices a vehicle at each point can move to first, and the time of that move.

    Returns ``(vertices, times)`` of shape ``(k, 1 + stencil)``; ``-1`` / ``inf`` where the
    candidate is blocked, off the raster, obstructed or against too strong a current.
    """
    return _join(graph, points, leaving=True)


def end_joins(graph: StencilGraph, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices from which each point is reached by one straight move, and that move's time."""
    return _join(graph, points, leaving=False)


def direct_times(graph: StencilGraph, sources: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Times of the direct moves ``sources[a] -> targets[b]``, shape ``(s, k)``.

    Only pairs whose cells coincide or are stencil neighbours get a finite time (when the
    segment is clear and the course feasible): farther pairs must use the graph, otherwise a
    long straight move would ignore the current's variation and the obstacles in between.
    """
    sources = np.asarray(sources, dtype=float).reshape(-1, 2)
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    out = np.full((sources.shape[0], targets.shape[0]), np.inf)
    if out.size == 0:
        return out
    sx, sy = graph.grid.cell_of(sources)
    tx, ty = graph.grid.cell_of(targets)
    dx = tx[None, :] - sx[:, None]
    dy = ty[None, :] - sy[:, None]
    allowed = np.zeros((7, 7), dtype=bool)
    allowed[3, 3] = True
    moves = offsets(graph.spec.stencil)
    allowed[moves[:, 0] + 3, moves[:, 1] + 3] = True
    near = (np.abs(dx) <= 3) & (np.abs(dy) <= 3)
    near[near] = allowed[dx[near] + 3, dy[near] + 3]
    a, b = np.nonzero(near)
    if a.size:
        t = move_times(sources[a], targets[b], graph.spec.field, graph.speed)
        t[~segments_clear(graph, sources[a], targets[b])] = np.inf
        out[a, b] = t
    return out
