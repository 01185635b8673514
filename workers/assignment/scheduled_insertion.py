"""Cheapest insertion that keeps every time window: the extension of DTAA's and the insertion
auction's rules to windows, release times and optional targets.

A vehicle keeps its route ordered and scheduled (:mod:`workers.assignment.schedule`). Its bid
for a target is, over every insertion position, the least increase of its route's duration
(travel, waits, service, final leg) among the positions where the target's window *and every
window after it* are still met and the endurance holds (``total_time``), or its route's finish
after that insertion (``makespan``); ``inf`` when no position works. The schedule after each
candidate insertion is recomputed exactly (vectorised over the candidate targets), so an
accepted insertion never breaks a window. In time (legs as functions of their departure) the
legs after an insertion are chained at their new departure times, so a bid is the marginal
time in time: an insertion that delays the rest of the route into a slower current pays for
it.

Optional targets: the lowest bid of the auction wins as before, but the winner *declines* the
target, which is then skipped for good, when the insertion would raise the objective by more
than the target's prize: its bid itself for ``total_time``; for ``makespan`` how far its finish
would pass the current makespan (the largest finish among the winning bids so far, which every
vehicle has heard). The decision uses only the consensus values of the auction, so DTAA stays
distributed. An optional target no vehicle can fit is skipped; a required one is reported.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.split import SubCosts


class ScheduledInsertion:
    """Ordered, scheduled routes of the vehicles of one sub-problem and their insertion bids
    (module docstring); the interface of :class:`workers.assignment.insertion.InsertionRoutes`.

    Parameters
    ----------
    costs : SubCosts
    objective : {"total_time", "makespan"}
    """

    def __init__(self, costs: SubCosts, objective: str) -> None:
        self.costs = costs
        self.objective = objective
        self.routes: list[list[int]] = [[] for _ in range(costs.m)]
        self.duration = np.zeros(costs.m)
        self.span = 0.0  # current makespan: the latest finish of a non-empty route
        self._best = [self._insertions(v) for v in range(costs.m)]

    def _insertions(self, v: int) -> tuple[np.ndarray, np.ndarray]:
        return insertion_costs(self.costs, v, self.routes[v], float(self.duration[v]))

    def bids(self, v: int) -> np.ndarray:
        """``(nq,)`` bid of local vehicle ``v`` for every target (``inf``: it cannot fit)."""
        delta, _ = self._best[v]
        if self.objective == "makespan":
            return self.costs.release[v] + self.duration[v] + delta
        return delta.copy()

    def declines(self, v: int, j: int, bid: float) -> bool:
        """Whether the winner ``v`` skips target ``j`` at consensus ``bid``: its insertion
        would raise the objective by more than ``j``'s prize (module docstring)."""
        rise = max(0.0, bid - self.span) if self.objective == "makespan" else bid
        return bool(rise > self.costs.prize[j])

    def insert(self, v: int, j: int) -> None:
        """Insert target ``j`` into vehicle ``v``'s route where its bid placed it."""
        _, pos = self._best[v]
        self.routes[v].insert(int(pos[j]), int(j))
        self.duration[v] = self.costs.route_duration(v, self.routes[v])
        self.span = max(self.span, float(self.costs.release[v] + self.duration[v]))
        self._best[v] = self._insertions(v)


def insertion_costs(
    costs: SubCosts, v: int, route: list[int], duration: float
) -> tuple[np.ndarray, np.ndarray]:
    """For every target, the least increase of local vehicle ``v``'s route duration
    (``duration`` now) over the insertion positions that keep every window and the
    endurance, and that position (the lowest on ties); ``inf`` where none works or the target
    is on the route. In time every leg after the insertion is chained at its new departure."""
    c = costs
    plan = c.schedule(v, route)
    leave = [plan.departure] + [b + c.service[t] for b, t in zip(plan.starts, route, strict=True)]
    best = np.full(c.n, np.inf)
    pos = np.zeros(c.n, dtype=np.int64)
    targets = np.arange(c.n)
    for p in range(len(route) + 1):
        node = c.n + v if p == 0 else route[p - 1]
        arrive = c.arrival(v, node, targets, leave[p])  # (nq,) arrival at each candidate
        ok = arrive <= c.latest
        now = np.maximum(arrive, c.earliest) + c.service
        last = targets  # the node each candidate's chain has reached
        for t in route[p:]:
            arrive = c.arrival(v, last, t, now)
            ok &= arrive <= c.latest[t]
            now = np.maximum(arrive, c.earliest[t]) + c.service[t]
            last = np.full(c.n, t)
        with np.errstate(invalid="ignore"):
            after = c.end_arrival(v, last, now) - plan.departure
            delta = after - duration
        ok &= after <= c.endurance[v]
        delta = np.where(ok & ~np.isnan(delta), delta, np.inf)
        better = delta < best  # the lowest position on ties
        best = np.where(better, delta, best)
        pos = np.where(better, p, pos)
    best[list(route)] = np.inf
    return best, pos


def scheduled_insertion_routes(
    costs: SubCosts, objective: str
) -> tuple[list[list[int]], list[int], list[int]]:
    """The centralised scheduled insertion auction (the consensus DTAA reaches): local routes,
    the optional targets skipped, and the required targets no vehicle could fit."""
    state = ScheduledInsertion(costs, objective)
    free = np.ones(costs.n, dtype=bool)
    skipped: list[int] = []
    for _ in range(costs.n):
        bids = np.vstack([state.bids(v) for v in range(costs.m)])
        masked = np.where(free[None, :], bids, np.inf)
        r, v = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[v, r]):
            break
        free[r] = False
        if state.declines(int(v), int(r), float(masked[v, r])):
            skipped.append(int(r))
        else:
            state.insert(int(v), int(r))
    left = [int(j) for j in np.flatnonzero(free)]
    skipped += [j for j in left if np.isfinite(costs.prize[j])]
    required = [j for j in left if not np.isfinite(costs.prize[j])]
    return state.routes, sorted(skipped), required
