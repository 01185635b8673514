"""Maximum flow from one source on a small support graph (a numba kernel), for the cut
separation of :mod:`workers.assignment.lp_bound` and the branch-and-cut.

Integer capacities, Edmonds-Karp (shortest augmenting paths). The separation only needs to
know whether a target receives a flow of at least ``need`` and, where it does not, the
targets the source cannot reach in the residual graph of a maximum flow: that set is the
same for every maximum flow (the unique minimal minimum cut's sink side), so the cuts are
those scipy's ``maximum_flow`` gave, found some 20 times faster (no sparse-matrix
conversions per call).
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.jit import njit


def edge_lists(capacity: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The edges of the positive entries of the integer matrix ``capacity`` and their
    reverse edges, grouped by tail: ``(indptr, head, capacity, reverse)``."""
    u, v = np.nonzero(capacity > 0)
    c = capacity[u, v].astype(np.int64)
    count = u.size
    tails = np.concatenate([u, v])
    heads = np.concatenate([v, u])
    caps = np.concatenate([c, np.zeros(count, np.int64)])
    pair = np.concatenate([np.arange(count, 2 * count), np.arange(count)])
    order = np.argsort(tails, kind="stable")
    position = np.empty(2 * count, np.int64)
    position[order] = np.arange(2 * count)
    nodes = capacity.shape[0]
    indptr = np.zeros(nodes + 1, np.int64)
    np.add.at(indptr, tails + 1, 1)
    indptr = np.cumsum(indptr)
    return indptr, heads[order].astype(np.int64), caps[order], position[pair[order]]


@njit(cache=True)
def rooted_flow(
    indptr: np.ndarray,
    head: np.ndarray,
    capacity: np.ndarray,
    reverse: np.ndarray,
    source: int,
    sink: int,
    need: int,
) -> tuple[int, np.ndarray]:  # pragma: no cover - compiled
    """Flow from ``source`` to ``sink``, augmented until it reaches ``need`` or is maximum,
    and, if it stayed below ``need``, the nodes reachable from ``source`` in the residual
    graph (otherwise an all-false mask)."""
    nodes = indptr.size - 1
    residual = capacity.copy()
    flow = 0
    parent = np.empty(nodes, np.int64)
    queue = np.empty(nodes, np.int64)
    while flow < need:
        parent[:] = -1
        parent[source] = -2
        first, last = 0, 1
        queue[0] = source
        while first < last and parent[sink] == -1:
            u = queue[first]
            first += 1
            for e in range(indptr[u], indptr[u + 1]):
                if residual[e] > 0 and parent[head[e]] == -1:
                    parent[head[e]] = e
                    queue[last] = head[e]
                    last += 1
        if parent[sink] == -1:
            break
        bottleneck = need - flow
        v = sink
        while v != source:
            e = parent[v]
            bottleneck = min(bottleneck, residual[e])
            v = head[reverse[e]]
        v = sink
        while v != source:
            e = parent[v]
            residual[e] -= bottleneck
            residual[reverse[e]] += bottleneck
            v = head[reverse[e]]
        flow += bottleneck
    seen = np.zeros(nodes, np.bool_)
    if flow >= need:
        return flow, seen
    seen[source] = True
    first, last = 0, 1
    queue[0] = source
    while first < last:
        u = queue[first]
        first += 1
        for e in range(indptr[u], indptr[u + 1]):
            if residual[e] > 0 and not seen[head[e]]:
                seen[head[e]] = True
                queue[last] = head[e]
                last += 1
    return flow, seen


def warm() -> None:
    """Load the kernel now (compiling it into numba's cache the first time, about 1 s): a
    worker does this before it forks, so that a job does not pay it."""
    indptr, head, capacity, reverse = edge_lists(np.array([[0, 1], [0, 0]], dtype=np.int64))
    rooted_flow(indptr, head, capacity, reverse, 0, 1, 1)
