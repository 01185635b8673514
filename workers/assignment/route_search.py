"""Local search on the routes of one sub-problem, every move evaluated by chaining its legs at
their actual departure times: how ``hgs`` improves in time the routes PyVRP found on the
static surrogate (the lower envelope of the leg functions).

Moves, in passes of first improvement until a pass changes nothing (or ``max_passes``, or a
deadline):

* **relocate**: a visited target leaves its route for the best position of any route of the
  sub-problem (its own included), or, if it is optional, is dropped;
* **insert**: a skipped optional target goes to its best position if that beats its prize;
* **exchange**: two targets of different routes swap places;
* **reorder** within a route: two targets swap, a segment is reversed (2-opt), or a segment
  of two or three targets moves elsewhere in the route (or-opt).

A move is taken only when it lowers the sub-problem's objective (the summed route durations,
or the latest finish with ties broken by the summed durations, plus the prizes of the skipped
targets) and keeps every window and endurance. Candidates are scored from the unchanged
prefix of the route on, with the same float operations as :func:`workers.assignment.schedule.
chain_at`, so the durations the search keeps are those :func:`workers.assignment.solution.
route_duration` recomputes, and the routes pass :func:`workers.assignment.solution.
check_routes`.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from driftfleet.workers.assignment.schedule import within
from driftfleet.workers.assignment.split import SubCosts

MAX_PASSES = 50
"""Passes over every move before the search stops even if it still improves."""


class _State:
    """Routes, their durations and schedules' ready times, and the skipped targets."""

    def __init__(self, costs: SubCosts, routes: list[list[int]], objective: str) -> None:
        self.c = costs
        self.objective = objective
        self.routes = [list(r) for r in routes]
        self.duration = [self.duration_of(v, r) for v, r in enumerate(self.routes)]
        seen = {t for r in self.routes for t in r}
        self.skipped = [j for j in range(costs.n) if j not in seen]
        self.ready = [self._ready(v, r) for v, r in enumerate(self.routes)]

    def _tail(self, v: int, node: int, ready: float, seq: list[int]) -> float:
        # Finish of local vehicle v leaving `node` when ready at `ready` and serving `seq`;
        # inf when a window breaks. An empty route (node is the start) finishes at once.
        c = self.c
        now = ready
        for t in seq:
            arrive = c.arrive(v, node, t, now)
            if not within(arrive, float(c.latest[t])):
                return np.inf
            now = max(arrive, float(c.earliest[t])) + float(c.service[t])
            node = t
        if node == c.n + v:
            return now
        return c.arrive_end(v, node, now)

    def _fits(self, v: int, finish: float) -> float:
        # The duration of a route finishing at `finish`, inf beyond the endurance.
        release = float(self.c.release[v])
        duration = finish - release
        limit = float(self.c.endurance[v])
        return duration if duration <= limit * (1 + 1e-9) else np.inf

    def duration_of(self, v: int, route: list[int]) -> float:
        if not route:
            return 0.0
        return self._fits(v, self._tail(v, self.c.n + v, float(self.c.release[v]), route))

    def _ready(self, v: int, route: list[int]) -> list[float]:
        # ready[q]: when v is ready to leave the node before position q (q = 0: its start).
        c = self.c
        out = [float(c.release[v])]
        if route:
            plan = c.schedule(v, route)
            out += [b + float(c.service[t]) for b, t in zip(plan.starts, route, strict=True)]
        return out

    def node_before(self, v: int, route: list[int], q: int) -> int:
        return self.c.n + v if q == 0 else route[q - 1]

    def insertion(self, v: int, route: list[int], ready: list[float], j: int) -> tuple[float, int]:
        """Least duration of ``route`` with ``j`` inserted, and where (lowest on ties)."""
        best, where = np.inf, 0
        for q in range(len(route) + 1):
            finish = self._tail(v, self.node_before(v, route, q), ready[q], [j, *route[q:]])
            duration = self._fits(v, finish)
            if duration < best:
                best, where = duration, q
        return best, where

    def key(
        self, duration: list[float], skipped: list[int], changes: dict[int, list[int]] | None = None
    ) -> tuple[float, float]:
        """The objective of the routes with ``changes`` (vehicle: new route) applied, their
        durations ``duration`` and ``skipped`` left out, and the summed durations."""
        lost = float(sum(self.c.prize[j] for j in skipped))
        total = float(sum(duration))
        if self.objective != "makespan":
            return total + lost, 0.0
        changes = changes or {}
        finish = [
            float(self.c.release[v]) + d
            for v, d in enumerate(duration)
            if changes.get(v, self.routes[v])
        ]
        return max(finish, default=0.0) + lost, total

    def set(self, v: int, route: list[int], duration: float) -> None:
        self.routes[v] = route
        self.duration[v] = duration
        self.ready[v] = self._ready(v, route)


def _better(new: tuple[float, float], old: tuple[float, float]) -> bool:
    tol = 1e-9 * max(1.0, abs(old[0]))
    if new[0] < old[0] - tol:
        return True
    return abs(new[0] - old[0]) <= tol and new[1] < old[1] - 1e-9 * max(1.0, abs(old[1]))


def improve_routes(
    costs: SubCosts,
    routes: list[list[int]],
    objective: str,
    max_passes: int = MAX_PASSES,
    deadline: float | None = None,
) -> list[list[int]]:
    """Improve feasible local ``routes`` of one sub-problem by relocate, insert and exchange
    moves evaluated in time (module docstring); returns the routes (as good or better)."""
    s = _State(costs, routes, objective)
    if not all(np.isfinite(s.duration)):
        return [list(r) for r in routes]  # not feasible as given: nothing to improve from
    for _ in range(max_passes):
        changed = _relocate_pass(s, deadline)
        changed |= _insert_pass(s, deadline)
        changed |= _exchange_pass(s, deadline)
        changed |= _reorder_pass(s, deadline)
        if not changed or _late(deadline):
            break
    return s.routes


def departure_surrogate(costs: SubCosts, routes: list[list[int]]) -> SubCosts:
    """Fixed legs for PyVRP near ``routes`` (local, feasible or not): every leg out of a node
    takes its time in time when leaving that node as ``routes`` do (a start at its release,
    a visited target at the end of its service; the final legs likewise); legs out of the
    targets ``routes`` skip keep their lower envelope. Exact for ``routes`` themselves
    (holds included), an estimate for routes that visit targets at other times."""
    legs = costs.legs
    assert legs is not None
    n = costs.n
    start = costs.start.copy()
    between = costs.between.copy()
    end = costs.end.copy()
    targets = np.arange(n)
    for v in range(costs.m):
        release = float(costs.release[v])
        p = int(costs.profile[v])
        start[v] = legs.arrival(p, n + v, targets, release) - release
    leave = np.full(n, np.nan)
    for v, route in enumerate(routes):
        if not route:
            continue
        plan = costs.schedule(v, route)
        for b, t in zip(plan.starts, route, strict=True):
            leave[t] = b + float(costs.service[t])
        r = np.asarray(route)
        end[v, r] = legs.end_arrival(v, r, leave[r]) - leave[r]
    for i in np.flatnonzero(np.isfinite(leave)):
        for q in range(between.shape[0]):
            between[q, i] = legs.arrival(q, int(i), targets, leave[i]) - leave[i]
        between[:, i, i] = 0.0
    return replace(costs, start=start, between=between, end=end, legs=None)


def repair_routes(costs: SubCosts, routes: list[list[int]]) -> list[list[int]] | None:
    """Feasible routes from ``routes`` that may miss windows or endurances once chained in
    time: every route drops its first late target (or, past its endurance, its last) until it
    fits, then each dropped target goes to its best feasible position in any route, in the
    order dropped; an optional one that fits nowhere stays skipped. ``None`` if a required
    target fits nowhere."""
    s = _State(costs, [[] for _ in routes], "total_time")
    pool: list[int] = []
    for v, route in enumerate(routes):
        kept = list(route)
        while kept:
            plan = costs.schedule(v, kept)
            if plan.feasible and np.isfinite(s._fits(v, plan.finish)):
                break
            pool.append(kept.pop(plan.late if plan.late >= 0 else len(kept) - 1))
        s.set(v, kept, s.duration_of(v, kept))
    for j in pool:
        best, where = np.inf, (-1, 0, np.inf)
        for w in range(costs.m):
            d_new, q = s.insertion(w, s.routes[w], s.ready[w], j)
            if d_new - s.duration[w] < best:
                best, where = d_new - s.duration[w], (w, q, d_new)
        w, q, d_new = where
        if w < 0:
            if not np.isfinite(costs.prize[j]):
                return None
            continue
        route = s.routes[w]
        s.set(w, [*route[:q], j, *route[q:]], d_new)
    return s.routes


def _late(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() > deadline


def _relocate_pass(s: _State, deadline: float | None) -> bool:
    changed = False
    c = s.c
    for v in range(c.m):
        idx = 0
        while idx < len(s.routes[v]):
            if _late(deadline):
                return changed
            route = s.routes[v]
            j = route[idx]
            minus = route[:idx] + route[idx + 1 :]
            d_minus = s.duration_of(v, minus)
            if not np.isfinite(d_minus):
                idx += 1
                continue
            old = s.key(s.duration, s.skipped)
            best: tuple[tuple[float, float], int, list[int], float] | None = None
            if np.isfinite(c.prize[j]):
                duration = list(s.duration)
                duration[v] = d_minus
                best = (s.key(duration, [*s.skipped, j], {v: minus}), -1, minus, d_minus)
            ready_minus = s._ready(v, minus)
            for w in range(c.m):
                base, ready = (minus, ready_minus) if w == v else (s.routes[w], s.ready[w])
                d_new, q = s.insertion(w, base, ready, j)
                if not np.isfinite(d_new):
                    continue
                duration = list(s.duration)
                duration[v] = d_minus
                duration[w] = d_new
                new_route = [*base[:q], j, *base[q:]]
                key = s.key(duration, s.skipped, {v: minus, w: new_route})
                if best is None or _better(key, best[0]):
                    best = (key, w, new_route, d_new)
            if best is None or not _better(best[0], old):
                idx += 1
                continue
            _, w, new_route, d_new = best
            changed = True
            if w < 0:
                s.set(v, minus, d_minus)
                s.skipped.append(j)
                continue  # the next target now sits at idx
            if w != v:
                s.set(v, minus, d_minus)
            s.set(w, new_route, d_new)
            idx += 1 if w == v else 0
    return changed


def _insert_pass(s: _State, deadline: float | None) -> bool:
    changed = False
    for j in sorted(s.skipped):
        if _late(deadline):
            return changed
        old = s.key(s.duration, s.skipped)
        rest = [t for t in s.skipped if t != j]
        best: tuple[tuple[float, float], int, int, float] | None = None
        for w in range(s.c.m):
            d_new, q = s.insertion(w, s.routes[w], s.ready[w], j)
            if not np.isfinite(d_new):
                continue
            duration = list(s.duration)
            duration[w] = d_new
            key = s.key(duration, rest, {w: [j]})
            if best is None or _better(key, best[0]):
                best = (key, w, q, d_new)
        if best is not None and _better(best[0], old):
            _, w, q, d_new = best
            route = s.routes[w]
            s.set(w, [*route[:q], j, *route[q:]], d_new)
            s.skipped = rest
            changed = True
    return changed


def _exchange_pass(s: _State, deadline: float | None) -> bool:
    changed = False
    c = s.c
    for v in range(c.m):
        for w in range(v + 1, c.m):
            a = 0
            while a < len(s.routes[v]):
                b = 0
                while b < len(s.routes[w]):
                    if _late(deadline):
                        return changed
                    rv, rw = s.routes[v], s.routes[w]
                    j, k = rv[a], rw[b]
                    fv = s._tail(v, s.node_before(v, rv, a), s.ready[v][a], [k, *rv[a + 1 :]])
                    dv = s._fits(v, fv)
                    if np.isfinite(dv):
                        fw = s._tail(w, s.node_before(w, rw, b), s.ready[w][b], [j, *rw[b + 1 :]])
                        dw = s._fits(w, fw)
                        if np.isfinite(dw):
                            duration = list(s.duration)
                            duration[v], duration[w] = dv, dw
                            if _better(s.key(duration, s.skipped), s.key(s.duration, s.skipped)):
                                s.set(v, [*rv[:a], k, *rv[a + 1 :]], dv)
                                s.set(w, [*rw[:b], j, *rw[b + 1 :]], dw)
                                changed = True
                    b += 1
                a += 1
    return changed


def _reorders(route: list[int]) -> list[tuple[int, list[int]]]:
    # Every swap, reversal and move of a 2- or 3-segment: (first changed position, route).
    size = len(route)
    out = []
    for a in range(size):
        for b in range(a + 1, size):
            swapped = list(route)
            swapped[a], swapped[b] = swapped[b], swapped[a]
            out.append((a, swapped))
            if b > a + 1:
                out.append((a, [*route[:a], *route[a : b + 1][::-1], *route[b + 1 :]]))
    for length in (2, 3):
        for a in range(size - length + 1):
            segment, rest = route[a : a + length], route[:a] + route[a + length :]
            for q in range(len(rest) + 1):
                if q != a:
                    out.append((min(a, q), [*rest[:q], *segment, *rest[q:]]))
    return out


def _reorder_pass(s: _State, deadline: float | None) -> bool:
    changed = False
    for v in range(s.c.m):
        improved = True
        while improved:
            improved = False
            route, ready = s.routes[v], s.ready[v]
            for first, candidate in _reorders(route):
                if _late(deadline):
                    return changed
                finish = s._tail(
                    v, s.node_before(v, candidate, first), ready[first], candidate[first:]
                )
                duration = s._fits(v, finish)
                if not np.isfinite(duration):
                    continue
                trial = list(s.duration)
                trial[v] = duration
                if _better(s.key(trial, s.skipped), s.key(s.duration, s.skipped)):
                    s.set(v, candidate, duration)
                    changed = improved = True
                    break
    return changed
