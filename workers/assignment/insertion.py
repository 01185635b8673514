"""Routes grown by cheapest feasible insertion: the extension of DTAA's rules to mission
constraints (service time, recovery points, endurance, makespan).

With constraints the paper's bid (eq. 7, the time from the nearest node already in ``o_j``)
no longer measures what a target costs: its service time, the change of the final leg to the
recovery point and the endurance all depend on *where* in the route it goes. So each vehicle
keeps its route ordered while it wins targets and bids, for every target, the cheapest
increase of its route's duration over all insertion positions (the cost eqs. 11-12 minimise,
now with service and the final leg), or, for the ``makespan`` objective, the duration its
route would then have. A bid whose route would exceed the vehicle's endurance is ``inf``: the
vehicle does not bid. Every bid is computed from the vehicle's own route only, so the auction
stays distributed; the winner inserts the target where it bid, and the route is final when
the auction ends (no re-ordering, which could break the endurance).
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.split import SubCosts


class InsertionRoutes:
    """Ordered routes of the vehicles of one sub-problem and their insertion bids.

    Parameters
    ----------
    costs : SubCosts
    objective : {"total_time", "makespan"}
        ``total_time`` bids the increase of the route duration, ``makespan`` the duration
        after the insertion.
    """

    def __init__(self, costs: SubCosts, objective: str) -> None:
        self.costs = costs
        self.objective = objective
        self.routes: list[list[int]] = [[] for _ in range(costs.m)]
        self.duration = np.zeros(costs.m)
        self._best = [self._insertions(v) for v in range(costs.m)]

    def _insertions(self, v: int) -> tuple[np.ndarray, np.ndarray]:
        # Position k inserts between node k - 1 (the start for k = 0) and node k (the
        # recovery point for k = len(route)); an empty route has no legs to replace.
        c = self.costs
        between = c.vehicle_between(v)
        r = np.asarray(self.routes[v], dtype=np.int64)
        frm = np.vstack([c.start[v][None, :], between[r]])  # (L+1, nq): node k-1 -> j
        nxt = np.vstack([between[:, r].T, c.end[v][None, :]])  # (L+1, nq): j -> node k
        if r.size:
            base = np.concatenate([[c.start[v, r[0]]], between[r[:-1], r[1:]], [c.end[v, r[-1]]]])
        else:
            base = np.zeros(1)
        with np.errstate(invalid="ignore"):
            marg = frm + c.service[None, :] + nxt - base[:, None]
        marg = np.where(np.isnan(marg), np.inf, marg)
        pos = np.argmin(marg, axis=0)  # lowest position on ties
        delta = marg[pos, np.arange(c.n)]
        after = self.duration[v] + delta
        delta = np.where(after <= c.endurance[v], delta, np.inf)
        return delta, pos

    def bids(self, v: int) -> np.ndarray:
        """``(nq,)`` bid of local vehicle ``v`` for every target (``inf``: it cannot fit)."""
        delta, _ = self._best[v]
        if self.objective == "makespan":
            return self.duration[v] + delta
        return delta.copy()

    def declines(self, v: int, j: int, bid: float) -> bool:
        """Never: without prizes every target is required
        (:class:`workers.assignment.scheduled_insertion.ScheduledInsertion` may decline)."""
        return False

    def insert(self, v: int, j: int) -> None:
        """Insert target ``j`` into vehicle ``v``'s route where its bid placed it."""
        _, pos = self._best[v]
        self.routes[v].insert(int(pos[j]), int(j))
        self.duration[v] = self.costs.route_duration(v, self.routes[v])
        self._best[v] = self._insertions(v)


def insertion_routes(costs: SubCosts, objective: str) -> tuple[list[list[int]], list[int]]:
    """The centralised insertion auction (the consensus DTAA reaches on a connected network):
    repeatedly the lowest ``(bid, target, vehicle)`` wins. Returns the local routes and the
    targets no vehicle could fit within its endurance (empty when all were served)."""
    state = InsertionRoutes(costs, objective)
    free = np.ones(costs.n, dtype=bool)
    for _ in range(costs.n):
        bids = np.vstack([state.bids(v) for v in range(costs.m)])
        masked = np.where(free[None, :], bids, np.inf)
        r, v = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[v, r]):
            break
        state.insert(int(v), int(r))
        free[r] = False
    return state.routes, [int(j) for j in np.flatnonzero(free)]
