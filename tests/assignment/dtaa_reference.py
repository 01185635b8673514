"""The round-by-round simulation of DTAA's auction (Algorithm 2): every vehicle's lists are
exchanged with its neighbours in every synchronous round. Slow (O(edges x n) per round); the
tests use it as the oracle of the production auction, which computes the same lists, rounds
and messages from hop distances."""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.dtaa import AuctionResult
from driftfleet.workers.assignment.split import SubCosts
from driftfleet.workers.errors import AssignmentError


def reference_auction(costs: SubCosts, members: np.ndarray, adjacency: np.ndarray) -> AuctionResult:
    """Algorithm 2 exchanged round by round, as the service computed it before the auction
    kept only each target's best bid: the oracle of ``distributed_auction``, with the same
    arguments, result and errors."""
    m = adjacency.shape[0]
    nq = costs.n
    # own[i, r]: eq. (7) for every fleet vehicle; infinite without the capability.
    own = np.full((m, nq), np.inf)
    own[members] = costs.start
    local_of = {int(g): v for v, g in enumerate(members)}
    assigned: list[list[int]] = [[] for _ in members]
    unassigned = np.arange(nq)
    rounds = messages = 0
    per_round = int(adjacency.sum()) - m
    # CSR neighbour lists: a round is a gather of the neighbours' states and a segmented min
    # (O(edges x U) instead of the dense O(m^2 x U)); it reads the same sets, so the result
    # is the same. A vehicle without neighbours (no self-loop) keeps the sentinel m.
    rows, nbr_idx = np.nonzero(adjacency)
    degree = np.bincount(rows, minlength=m)
    seg_start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    lonely = degree == 0
    while unassigned.size:
        bids = own[:, unassigned]
        # order[:, r] lists vehicles by (bid, index); rank is its inverse permutation.
        order = np.argsort(bids, axis=0, kind="stable")
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, np.arange(m)[:, None], axis=0)
        state = rank  # vehicle j holds its own bid: beta_jr = j
        for _ in range(m):
            new = neighbour_min(state, nbr_idx, seg_start, lonely, m)
            rounds += 1
            messages += per_round
            if np.array_equal(new, state):
                break
            state = new
        cols = np.arange(unassigned.size)
        beta = order[state, cols[None, :]]  # (m, U): winner each vehicle believes in
        c = bids[beta, cols[None, :]]
        pick = np.argmin(c, axis=1)  # each vehicle's own r* (eq. 9), lowest index on ties
        if not (pick == pick[0]).all():
            raise RuntimeError("DTAA vehicles disagree on r*; the network is not connected")
        u = int(pick[0])
        if not np.isfinite(c[0, u]):
            raise AssignmentError("no vehicle can reach any of the remaining targets", ("targets",))
        winner = int(beta[0, u])
        r_star = int(unassigned[u])
        v = local_of[winner]
        assigned[v].append(r_star)
        own[winner] = np.minimum(own[winner], costs.vehicle_between(v)[r_star])
        unassigned = np.delete(unassigned, u)
    return AuctionResult(tuple(tuple(a) for a in assigned), rounds, messages)


def neighbour_min(
    state: np.ndarray, nbr_idx: np.ndarray, seg_start: np.ndarray, lonely: np.ndarray, m: int
) -> np.ndarray:
    """``out[j] = min(state[i] for i in neighbours(j))`` row-wise; ``m`` for no neighbour."""
    out = np.full_like(state, m)
    if nbr_idx.size:
        # Starts of the non-empty segments only: strictly increasing, each segment running to
        # the next start (empty segments hold no entries, so they cut nothing short).
        out[~lonely] = np.minimum.reduceat(state[nbr_idx], seg_start[~lonely], axis=0)
    return out
