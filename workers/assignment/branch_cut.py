"""Branch-and-cut on the path-cover formulation of :mod:`workers.assignment.lp_bound`.

The arcs become 0/1 variables and HiGHS' MIP solver branches; the cuts found for the LP bound
are in from the start, and every integer solution with a subtour (targets on a cycle no
vehicle reaches) gets the cut of each cycle, after which the MIP is solved again, until the
integer optimum has none. Before that, reduced-cost fixing with the LP duals drops every arc
``a`` with ``bound + rc_a > incumbent``: a plan using it costs at least that much (see
``LPBound``), so the arcs left contain every plan better than the incumbent.

Vehicles are grouped by (speed profile, recovery point) and each group has its own copy of
the target arcs and end arcs with flow conservation (see ``_PathMIP``), so the model is exact
for heterogeneous fleets and per-vehicle recovery points; endurances are not modelled
(:func:`modelable` says so, and the caller uses the Held-Karp search or refuses).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import highspy
import numpy as np
from driftfleet.workers.assignment.lp_bound import ArcCosts, LPBound, lp_bound
from driftfleet.workers.assignment.split import SubCosts

MIP_REL_GAP = 1e-7
"""HiGHS' relative MIP gap: a plan reported optimal is within this of the optimum."""


@dataclass(frozen=True)
class BCResult:
    """Routes (local indices), their total time, whether proven optimal, and the best bound
    the search established (certified LP bound, or the MIP's bound when it is higher)."""

    routes: list[list[int]]
    value: float
    optimal: bool
    bound: float
    seconds: float
    mip_runs: int
    columns: int


def modelable(costs: SubCosts) -> str | None:
    """Why the branch-and-cut model is not exact for ``costs``, or ``None`` if it is."""
    if np.isfinite(costs.endurance).any():
        return "endurance"
    return None


def groups_of(costs: SubCosts) -> np.ndarray:
    """``(m,)`` group of each vehicle: vehicles sharing a speed profile and a recovery point
    share a group (one flow commodity of the model)."""
    keys = [(int(costs.profile[v]), costs.end[v].tobytes()) for v in range(costs.m)]
    first: dict[tuple[int, bytes], int] = {}
    return np.array([first.setdefault(k, len(first)) for k in keys], dtype=np.int64)


class _PathMIP:
    """The 0/1 path cover with one flow commodity per vehicle group (profile, recovery
    point): ``x[v, j]``; per group ``g`` the arcs ``y_g[i, j]`` (that group's profile) and
    ``t_g[i]`` (its final leg). Rows: in- and out-degree 1 per target; per group and target the flow
    conservation ``x_g(., j) + y_g(., j) - y_g(j, .) - t_g[j] = 0`` (a route keeps its
    vehicle's profile and ends at its recovery point); ``x(v, .) <= 1``; the cuts on the
    arcs of all groups. With one group this is the LP bound's model with 0/1 arcs. The arcs
    kept come from reduced-cost fixing on the LP bound, which prices every group's copy of
    an arc no lower than the LP's (its costs are the minima over groups)."""

    def __init__(
        self, costs: SubCosts, keep_s: np.ndarray, keep_b: np.ndarray, keep_e: np.ndarray
    ) -> None:
        n, m = costs.n, costs.m
        self.n, self.m = n, m
        group = groups_of(costs)
        self.group_of = group
        count = int(group.max()) + 1
        kinds, tails, heads, grps, cost = [], [], [], [], []
        vs, vj = np.nonzero(keep_s)
        kinds.append(np.zeros(vs.size, np.int8))
        tails.append(vs)
        heads.append(vj)
        grps.append(group[vs])
        cost.append(costs.start[vs, vj] + costs.service[vj])
        bi, bj = np.nonzero(keep_b)
        ei = np.flatnonzero(keep_e)
        for g in range(count):
            v = int(np.flatnonzero(group == g)[0])
            legs = costs.between[costs.profile[v]][bi, bj]
            ok = np.isfinite(legs)
            kinds.append(np.ones(int(ok.sum()), np.int8))
            tails.append(bi[ok])
            heads.append(bj[ok])
            grps.append(np.full(int(ok.sum()), g))
            cost.append(legs[ok] + costs.service[bj[ok]])
            ends = costs.end[v][ei]
            kinds.append(np.full(ei.size, 2, np.int8))
            tails.append(ei)
            heads.append(np.zeros(ei.size, np.int64))
            grps.append(np.full(ei.size, g))
            cost.append(ends)
        self.kind = np.concatenate(kinds)
        self.tail = np.concatenate(tails).astype(np.int64)
        self.head = np.concatenate(heads).astype(np.int64)
        self.grp = np.concatenate(grps).astype(np.int64)
        c = np.concatenate(cost)
        cols = self.kind.size
        # Row layout: in-degree (n), out-degree (n), with several groups their flow
        # conservation (count * n), vehicles (m), then cuts. The out-degree rows are implied
        # by the others but make HiGHS' presolve and cuts work as on the LP bound's model.
        ncons = count * n if count > 1 else 0
        cons = 2 * n + self.grp * n
        rows, vals, owner = [], [], []
        k, i, j = self.kind, self.tail, self.head
        into = np.flatnonzero(k != 2)
        out = np.flatnonzero(k != 0)
        veh = np.flatnonzero(k == 0)
        rows += [j[into], n + i[out], 2 * n + ncons + i[veh]]
        vals += [np.ones(into.size), np.ones(out.size), np.ones(veh.size)]
        owner += [into, out, veh]
        if ncons:
            rows += [cons[into] + j[into], cons[out] + i[out]]
            vals += [np.ones(into.size), -np.ones(out.size)]
            owner += [into, out]
        row = np.concatenate(rows)
        val = np.concatenate(vals)
        col = np.concatenate(owner)
        order = np.lexsort((row, col))
        row, val, col = row[order], val[order], col[order]
        starts = np.searchsorted(col, np.arange(cols)).astype(np.int32)
        nrows = 2 * n + ncons + m
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        inf = highspy.kHighsInf
        lower = np.r_[np.ones(2 * n), np.zeros(ncons), np.full(m, -inf)]
        upper = np.r_[np.ones(2 * n), np.zeros(ncons), np.ones(m)]
        self.h.addRows(nrows, lower, upper, 0, np.zeros(nrows, np.int32), np.zeros(0, np.int32), [])
        self.h.addCols(
            cols, c, np.zeros(cols), np.ones(cols), row.size, starts, row.astype(np.int32), val
        )
        self.h.changeColsIntegrality(
            cols,
            np.arange(cols, dtype=np.int32),
            np.full(cols, highspy.HighsVarType.kInteger),
        )
        self.index = {
            (int(a), int(b), int(d), int(e)): q
            for q, (a, b, d, e) in enumerate(zip(k, i, j, self.grp, strict=True))
        }

    def add_cuts(self, sets: list[np.ndarray]) -> None:
        if not sets:
            return
        k, i, j = self.kind, self.tail, self.head
        starts, indices, count = [], [], 0
        for s in sets:
            enters = s[j] & ((k == 0) | ((k == 1) & ~s[i]))
            cols = np.flatnonzero(enters)
            starts.append(count)
            indices.append(cols)
            count += cols.size
        idx = np.concatenate(indices).astype(np.int32)
        inf = highspy.kHighsInf
        self.h.addRows(
            len(sets),
            np.ones(len(sets)),
            np.full(len(sets), inf),
            idx.size,
            np.asarray(starts, dtype=np.int32),
            idx,
            np.ones(idx.size),
        )

    def start_values(self, routes: list[list[int]]) -> np.ndarray:
        x = np.zeros(self.kind.size)
        for v, r in enumerate(routes):
            if r:
                g = int(self.group_of[v])
                x[self.index[(0, v, r[0], g)]] = 1
                for a, b in itertools.pairwise(r):
                    x[self.index[(1, a, b, g)]] = 1
                x[self.index[(2, r[-1], 0, g)]] = 1
        return x


def _duration(costs: SubCosts, routes: list[list[int]]) -> float:
    return float(sum(costs.route_duration(v, r) for v, r in enumerate(routes)))


def _subtours(succ: np.ndarray, first: np.ndarray) -> list[np.ndarray]:
    """Cycles of targets not reached from any vehicle (``succ[i]`` the next target or -1,
    ``first[v]`` vehicle ``v``'s first target or -1)."""
    n = succ.size
    reached = np.zeros(n, dtype=bool)
    for j in first[first >= 0]:
        while j >= 0 and not reached[j]:
            reached[j] = True
            j = succ[j]
    cycles = []
    for s in np.flatnonzero(~reached):
        if reached[s]:
            continue
        mask = np.zeros(n, dtype=bool)
        j = s
        while j >= 0 and not mask[j] and not reached[j]:
            mask[j] = True
            j = succ[j]
        reached |= mask
        cycles.append(mask)
    return cycles


def branch_and_cut(
    costs: SubCosts,
    incumbent: list[list[int]] | None = None,
    time_limit: float = 120.0,
    lp: LPBound | None = None,
) -> BCResult:
    """Optimal routes of one modelable sub-problem (see :func:`modelable`), or the best found
    within ``time_limit`` seconds.

    Parameters
    ----------
    costs : SubCosts
    incumbent : list of list of int, optional
        A feasible plan (local indices), e.g. from HGS: it bounds the search and is returned
        if nothing better is found.
    time_limit : float
    lp : LPBound, optional
        The LP bound of ``costs`` if already computed.
    """
    t0 = time.perf_counter()
    n, m = costs.n, costs.m
    if n == 0:
        return BCResult([[] for _ in range(m)], 0.0, True, 0.0, 0.0, 0, 0)
    arcs = ArcCosts.of(costs)
    lp = lp if lp is not None else lp_bound(costs, time_limit=time_limit / 4)
    best_routes = incumbent
    upper = _duration(costs, incumbent) if incumbent is not None else np.inf
    bound = lp.value if lp is not None else 0.0
    if incumbent is not None and upper <= bound * (1 + MIP_REL_GAP):
        return BCResult(incumbent, upper, True, bound, time.perf_counter() - t0, 0, 0)

    # Reduced-cost fixing: keep the arcs a plan no worse than the incumbent may use.
    slack = upper * (1 + 1e-9) + 1e-9
    if lp is not None and np.isfinite(upper):
        keep_s = np.isfinite(arcs.start) & (bound + np.maximum(lp.rc_start, 0) <= slack)
        keep_b = np.isfinite(arcs.between) & (bound + np.maximum(lp.rc_between, 0) <= slack)
        keep_e = np.isfinite(arcs.end) & (bound + np.maximum(lp.rc_end, 0) <= slack)
    else:
        keep_s, keep_b, keep_e = (np.isfinite(a) for a in (arcs.start, arcs.between, arcs.end))
    if incumbent is not None:  # its arcs pass the test in exact arithmetic; rounding aside
        for v, r in enumerate(incumbent):
            if r:
                keep_s[v, r[0]] = True
                keep_b[r[:-1], r[1:]] = True
                keep_e[r[-1]] = True
    model = _PathMIP(costs, keep_s, keep_b, keep_e)
    cuts = list(lp.cuts) if lp is not None else []
    # Two-target subtours are the integer solutions' most common ones: forbid all of them
    # up front (y[i, j] + y[j, i] <= 1 as the cut "{i, j} is entered from outside").
    i2, j2 = np.nonzero(np.triu(keep_b & keep_b.T, 1))
    for a, b in zip(i2.tolist(), j2.tolist(), strict=True):
        pair = np.zeros(n, dtype=bool)
        pair[[a, b]] = True
        cuts.append(pair)
    model.add_cuts(cuts)
    h = model.h
    h.setOptionValue("mip_rel_gap", MIP_REL_GAP)
    h.setOptionValue("mip_abs_gap", 1e-9)
    start_values = model.start_values

    runs = 0
    optimal = False
    while True:
        left = time_limit - (time.perf_counter() - t0)
        if left <= 0:
            break
        h.setOptionValue("time_limit", float(left))
        if best_routes is not None:
            x0 = start_values(best_routes)
            sol0 = highspy.HighsSolution()
            sol0.col_value = x0.tolist()
            sol0.value_valid = True
            h.setSolution(sol0)
        h.run()
        runs += 1
        status = h.getModelStatus()
        info = h.getInfo()
        if status == highspy.HighsModelStatus.kInfeasible:
            # No plan within the kept arcs beats the incumbent: it is optimal (or none exists).
            optimal = best_routes is not None
            if optimal:
                bound = max(bound, upper)
            break
        sol = h.getSolution()
        if not sol.value_valid:
            break
        x = np.asarray(sol.col_value) > 0.5
        succ = np.full(n, -1, dtype=np.int64)
        first = np.full(m, -1, dtype=np.int64)
        k, i, j = model.kind[x], model.tail[x], model.head[x]
        succ[i[k == 1]] = j[k == 1]
        first[i[k == 0]] = j[k == 0]
        cycles = _subtours(succ, first)
        finished = status == highspy.HighsModelStatus.kOptimal
        if not cycles:
            routes = []
            for v in range(m):
                r, t = [], int(first[v])
                while t >= 0:
                    r.append(t)
                    t = int(succ[t])
                routes.append(r)
            value = _duration(costs, routes)
            if value < upper:
                best_routes, upper = routes, value
            if finished:
                optimal = True
                bound = max(bound, min(upper, float(info.mip_dual_bound)))
                break
            bound = max(bound, min(upper, float(info.mip_dual_bound)))
            break  # time limit reached with a feasible plan
        if not finished and time_limit - (time.perf_counter() - t0) <= 0:
            bound = max(bound, min(upper, float(info.mip_dual_bound)))
            break
        model.add_cuts(cycles)
    if best_routes is None:
        best_routes = [[] for _ in range(m)]
        upper = np.inf
    return BCResult(
        routes=[list(map(int, r)) for r in best_routes],
        value=float(upper),
        optimal=optimal,
        bound=float(bound),
        seconds=time.perf_counter() - t0,
        mip_runs=runs,
        columns=int(model.kind.size),
    )
