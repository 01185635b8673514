"""Time-to-go fields: for each target point, the minimum time from every free cell to it.

Why Dijkstra on the *reversed* graph, one run per target: the assignment reads only
``t(., target)`` (a leg always ends at a target), so ``n`` runs cover every entry the matrix
needs, against ``n + m`` forward runs (one per node) for the naive approach. With the paper's
``n = 50..90`` targets and ``m = 10`` vehicles that is 10-17 % fewer runs; in practice the
predecessor tree that routes need costs about as much again, so on raw speed the two are
roughly even (see ``benchmarks/results/planning.md``). The real gain is reuse: the fields do
not depend on the vehicles, so a re-plan after vehicles moved costs only ``times_from`` (a
gather over a few cells per vehicle, milliseconds for 100 points) instead of new Dijkstra
runs, and the target chunks can be fanned out over several workers. Forward runs would only
win with far fewer sources than targets, which the contract's matrix (every target is also a
source) never has.

The exact target point is joined by a virtual vertex per target with one edge from each of
its arrival candidates (``joins.end_joins``); one Dijkstra call from the virtual vertices
then gives times to the *exact* point, ties and all, with no post-processing. In the reversed
graph a virtual vertex has edges out to cells but none in, so a run never meets another
target's virtual vertex: splitting the targets into chunks gives bit-identical results.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from driftfleet.workers.errors import PlanningError, point
from driftfleet.workers.planning.graph import StencilGraph
from driftfleet.workers.planning.joins import direct_times, end_joins, start_joins
from scipy import sparse
from scipy.sparse.csgraph import dijkstra


@dataclass(frozen=True, eq=False)
class TargetFields:
    """Time-to-go fields of ``k`` target points on one graph.

    Attributes
    ----------
    times : ndarray, shape (k, n_free)
        Minimum time (s) from each free-cell centre to the exact target point; ``inf`` when
        unreachable.
    next_hop : ndarray of int32, shape (k, n_free)
        Next cell on the way to the target; -1 where the next move is the final straight
        move onto the target point (or the cell cannot reach it).
    points : ndarray, shape (k, 2)
    """

    times: np.ndarray
    next_hop: np.ndarray
    points: np.ndarray

    def __len__(self) -> int:
        return int(self.points.shape[0])


def check_in_free_cells(graph: Any, points: np.ndarray, kind: str) -> None:
    """Raise ``PlanningError`` (path ``(kind, i, "position")``) for the first point outside
    the region or in a blocked cell of ``graph`` (either planner's)."""
    bad = ~graph.spec.region.contains(points) | (graph.vertex_of(points) < 0)
    for i in np.flatnonzero(bad)[:1]:
        raise PlanningError(
            f"point {point(points[i])} is outside the region or in a blocked cell",
            (kind, int(i), "position"),
        )


def _augmented_reverse(
    graph: StencilGraph, cand: np.ndarray, join: np.ndarray
) -> sparse.csr_matrix:
    """Reversed graph plus one virtual vertex per target with edges to its arrival cells."""
    rev = graph.reverse_csr
    n = graph.n_free
    k = cand.shape[0]
    valid = cand >= 0
    counts = valid.sum(axis=1)
    indptr = np.concatenate([rev.indptr, rev.indptr[-1] + np.cumsum(counts)]).astype(np.int32)
    indices = np.concatenate([rev.indices, cand[valid]]).astype(np.int32)
    data = np.concatenate([rev.data, join[valid]])
    return sparse.csr_matrix((data, indices, indptr), shape=(n + k, n + k))


def target_fields(graph: StencilGraph, target_points: np.ndarray) -> TargetFields:
    """Time-to-go fields for ``target_points`` (k, 2): one Dijkstra call, ``k`` sources.

    Raises
    ------
    PlanningError
        If a point is outside the region or in a blocked cell (path
        ``("targets", i, "position")``, ``i`` local to this call).
    """
    points = np.array(target_points, dtype=float).reshape(-1, 2)
    n = graph.n_free
    k = points.shape[0]
    if k == 0:
        return TargetFields(np.zeros((0, n)), np.zeros((0, n), dtype=np.int32), points)
    check_in_free_cells(graph, points, "targets")
    cand, join = end_joins(graph, points)
    aug = _augmented_reverse(graph, cand, join)
    dist, pred = dijkstra(aug, directed=True, indices=np.arange(n, n + k), return_predecessors=True)
    # Views, not copies: the k virtual columns are negligible, a copy of (k, n) is not.
    times = dist[:, :n]
    next_hop = pred[:, :n]
    # A predecessor that is a virtual vertex means "then straight onto the point"; scipy's
    # -9999 means unreachable. Both become -1, in place.
    np.putmask(next_hop, next_hop >= n, -1)
    np.maximum(next_hop, -1, out=next_hop)
    if next_hop.dtype != np.int32:
        next_hop = next_hop.astype(np.int32)
    for arr in (times, next_hop, points):
        arr.setflags(write=False)
    return TargetFields(times, next_hop, points)


def concat_fields(parts: Sequence[TargetFields]) -> TargetFields:
    """Stack fields computed for chunks of targets (in order) into one ``TargetFields``."""
    if not parts:
        raise ValueError("concat_fields needs at least one part")
    times = np.concatenate([p.times for p in parts], axis=0)
    hop = np.concatenate([p.next_hop for p in parts], axis=0)
    points = np.concatenate([p.points for p in parts], axis=0)
    for arr in (times, hop, points):
        arr.setflags(write=False)
    return TargetFields(times, hop, points)


@dataclass(frozen=True)
class LegChoices:
    """How each (source, target) leg starts: best time, first vertex or direct move."""

    times: np.ndarray  # (s, k)
    first_vertex: np.ndarray  # (s, k) int32, -1 for a direct move or no path
    first_join: np.ndarray  # (s, k) time of the first move (source -> first vertex)
    direct: np.ndarray  # (s, k) bool


def leg_choices(graph: StencilGraph, fields: TargetFields, source_points: np.ndarray) -> LegChoices:
    """The start join (see ``joins``) of every source to every target, minimised."""
    src = np.asarray(source_points, dtype=float).reshape(-1, 2)
    check_in_free_cells(graph, src, "sources")
    cand, join = start_joins(graph, src)  # (s, J)
    safe = np.where(cand >= 0, cand, 0)
    via = join[None, :, :] + fields.times[:, safe]  # (k, s, J)
    via = np.where((cand >= 0)[None, :, :], via, np.inf)
    best = np.argmin(via, axis=2)  # (k, s)
    via_best = np.take_along_axis(via, best[:, :, None], axis=2)[:, :, 0].T  # (s, k)
    first = np.take_along_axis(cand, best.T, axis=1)  # (s, k)
    first_join = np.take_along_axis(join, best.T, axis=1)
    direct = direct_times(graph, src, fields.points)
    use_direct = direct <= via_best
    times = np.where(use_direct, direct, via_best)
    reachable = np.isfinite(times)
    first = np.where(use_direct | ~reachable, -1, first).astype(np.int32)
    return LegChoices(
        times, first, np.where(use_direct, direct, first_join), use_direct & reachable
    )


def times_from(graph: StencilGraph, fields: TargetFields, source_points: np.ndarray) -> np.ndarray:
    """Time (s) from each exact source point (s, 2) to each target of ``fields``: (s, k).

    Uses the start join of ``joins`` (minimum over the source's own cell, its stencil
    neighbours and a direct move to a nearby target); zero when the source point equals the
    target point. ``inf`` marks an unreachable pair.

    Raises
    ------
    PlanningError
        If a source is outside the region or in a blocked cell (path ``("sources", i,
        "position")``).
    """
    return leg_choices(graph, fields, source_points).times
