"""Lower bounds on the optimal total travel time (Section 4.2 and a certified replacement).

The graph ``G_q`` of sub-problem ``q`` has the vehicles of ``R_q`` and the targets of ``T_q``
as nodes; a vehicle-to-target edge uses that vehicle's profile and a target-to-target edge
the fastest profile present in ``R_q``, which keeps every bound below the heterogeneous
optimum.

* :func:`paper_lower_bound` is Algorithm 1, the extended Prim algorithm. On asymmetric costs
  Prim's greedy tree is *not* a minimum arborescence, so this "bound" can exceed the optimum
  (``paper_q < 1`` is then possible); it is reported for comparison with the paper only.
* :func:`lower_bound` is certified: per sub-problem the largest of the LP relaxation of the
  open path cover with cut constraints (:mod:`workers.assignment.lp_bound`, the tightest by
  far; :func:`best_bound` names the winner) and the two combinatorial bounds kept as
  fall-backs, (a) a minimum-cost
  arborescence (Chu-Liu/Edmonds) rooted at a super-root joined to every vehicle at zero cost,
  and (b) the assignment relaxation in which each target takes one predecessor (a target or a
  vehicle) and every node has at most one successor. Every feasible set of open routes is
  feasible for both relaxations.

With mission constraints the certified bounds extend soundly. Total time: the travel bound,
plus every target's service time (each visit takes it), plus the cheapest final leg to a
recovery point (some route is non-empty and ends with one). Makespan: the larger of the
longest single-target route (some vehicle must serve each target: at best the fastest one on
a route of its own, travel, service and final leg) and the total-time bound shared over the
``|R_q|`` vehicles (the longest route is at least the mean). Endurances only remove solutions,
so both stay below the constrained optimum. The overall makespan bound is the largest over
capabilities, the total-time bound the sum.

In time (legs as functions of their departure) the costs are the lower envelope of the leg
functions, and a leg's duration at any departure is at least its envelope: every route takes
at least as long in time as on the envelope, so every bound here stays certified unchanged.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.lp_bound import lp_bound
from driftfleet.workers.assignment.lsap import linear_sum_assignment
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, split, sub_costs


def prim_bound(costs: SubCosts) -> float:
    """Algorithm 1 on one sub-problem: weight of the extended-Prim generalised arborescence."""
    if costs.n == 0:
        return 0.0
    between = costs.min_between()
    best = costs.start.min(axis=0)  # cheapest edge from the current tree into each target
    free = np.ones(costs.n, dtype=bool)
    total = 0.0
    for _ in range(costs.n):
        cand = np.where(free, best, np.inf)
        p = int(np.argmin(cand))
        total += float(cand[p])
        free[p] = False
        best = np.minimum(best, between[p])
    return total


def min_arborescence(weights: np.ndarray, root: int = 0) -> float:
    """Weight of a minimum spanning arborescence rooted at ``root`` (Chu-Liu/Edmonds).

    Dense O(V^3) contraction on numpy arrays: at most V/2 contractions, each a vectorised
    O(V^2) reweighting. ``weights[u, v]`` is the cost of edge ``u -> v``; ``np.inf`` means
    no edge; the diagonal is ignored. Returns ``np.inf`` if some node is unreachable.
    """
    w = np.array(weights, dtype=np.float64, copy=True)
    total = 0.0
    while True:
        size = w.shape[0]
        np.fill_diagonal(w, np.inf)
        w[:, root] = np.inf
        pre = np.argmin(w, axis=0)
        inw = w[pre, np.arange(size)]
        pre[root], inw[root] = root, 0.0
        if not np.isfinite(inw).all():
            return float("inf")
        total += float(inw.sum())
        ids = np.full(size, -1, dtype=np.int64)
        seen = np.full(size, -1, dtype=np.int64)
        count = 0
        for v in range(size):
            x = v
            while seen[x] != v and ids[x] == -1 and x != root:
                seen[x] = v
                x = int(pre[x])
            if x != root and ids[x] == -1:
                # x closes a cycle found on this walk: contract it into one node.
                y = int(pre[x])
                while y != x:
                    ids[y] = count
                    y = int(pre[y])
                ids[x] = count
                count += 1
        if count == 0:
            return total
        rest = ids == -1
        ids[rest] = np.arange(count, count + int(rest.sum()))
        # Entering a contracted cycle at v replaces v's chosen in-edge: cost w - inw[v].
        reduced = w - inw[None, :]
        order = np.argsort(ids, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(ids[order]) != 0])
        reduced = reduced[order][:, order]
        reduced = np.minimum.reduceat(reduced, starts, axis=0)
        w = np.minimum.reduceat(reduced, starts, axis=1)
        root = int(ids[root])


def arborescence_bound(costs: SubCosts) -> float:
    """Minimum arborescence of ``G_q`` with all vehicles merged into a zero-cost super-root."""
    if costs.n == 0:
        return 0.0
    size = costs.n + 1
    w = np.full((size, size), np.inf)
    w[0, 1:] = costs.start.min(axis=0)
    w[1:, 1:] = costs.min_between()
    return min_arborescence(w, root=0)


def assignment_bound(costs: SubCosts) -> float:
    """Assignment relaxation: each target one predecessor, each node at most one successor."""
    if costs.n == 0:
        return 0.0
    between = costs.min_between().copy()
    np.fill_diagonal(between, np.inf)
    matrix = np.vstack([between, costs.start])  # rows: predecessors; columns: targets
    try:
        rows, cols = linear_sum_assignment(matrix)
    except ValueError:  # no finite assignment: the sub-problem itself is infeasible
        return float("inf")
    return float(matrix[rows, cols].sum())


def certified_bound(costs: SubCosts) -> float:
    """The larger of the arborescence and assignment bounds of one sub-problem."""
    return max(arborescence_bound(costs), assignment_bound(costs))


def mission_extra(costs: SubCosts) -> float:
    """What every solution adds to its travel time: all service times and at least the
    cheapest final leg (0 without targets, or with open routes)."""
    if costs.n == 0:
        return 0.0
    return float(costs.service.sum()) + float(costs.end.min())


def total_bound(costs: SubCosts) -> float:
    """Certified bound on the total time (travel, service, final legs) of one sub-problem;
    with optional targets, on the total time plus the prizes lost (:func:`prize_bound`).
    Time windows and release times are relaxed (waits only add time)."""
    if costs.has_prizes:
        return prize_bound(costs)
    return certified_bound(costs) + mission_extra(costs)


def prize_bound(costs: SubCosts) -> float:
    """Certified bound on total time plus lost prizes of one sub-problem with optional
    targets: both relaxations of :func:`certified_bound` with every arc into target ``j``
    costing its travel plus ``j``'s service, and a *skip arc* from the super-root (a skip row
    in the assignment) costing ``j``'s prize (``inf`` for a required target). A solution maps
    to one such arborescence (and assignment): a visited target takes its predecessor on its
    route, a skipped one its skip arc, so its cost, waits and final leg left out, is at most
    the solution's. Some route is non-empty when a target is required, so the cheapest final
    leg is added then."""
    n = costs.n
    if n == 0:
        return 0.0
    into = costs.min_between() + costs.service[None, :]
    root = np.minimum(costs.start.min(axis=0) + costs.service, costs.prize)
    w = np.full((n + 1, n + 1), np.inf)
    w[0, 1:] = root
    w[1:, 1:] = into
    tree = min_arborescence(w, root=0)
    np.fill_diagonal(into, np.inf)
    skips = np.full((n, n), np.inf)
    np.fill_diagonal(skips, costs.prize)
    matrix = np.vstack([into, costs.start + costs.service[None, :], skips])
    try:
        rows, cols = linear_sum_assignment(matrix)
        matched = float(matrix[rows, cols].sum())
    except ValueError:
        matched = float("inf")
    required = ~np.isfinite(costs.prize)
    extra = float(costs.end.min()) if required.any() else 0.0
    return max(tree, matched) + extra


def makespan_bound(costs: SubCosts) -> float:
    """Certified bound on the longest route duration of one sub-problem (module docstring)."""
    if costs.n == 0:
        return 0.0
    # Only a required target must be on some route; a vehicle finishes no earlier than its
    # release plus the shortest chain of legs through that target. (Adding a zero release
    # leaves every float as it was.)
    alone = costs.visit_bound() + costs.release[:, None]
    required = ~np.isfinite(costs.prize)
    single = float(alone.min(axis=0)[required].max()) if required.any() else 0.0
    return max(single, total_bound(costs) / costs.m)


def endurance_shortfall(costs: SubCosts) -> str | None:
    """Why the endurances of one sub-problem certainly cannot be met, or ``None``: the
    total-time bound exceeds the summed endurances, or the makespan bound the largest one
    (every feasible solution has total <= sum and makespan <= max of the endurances)."""
    if costs.n == 0 or not np.isfinite(costs.endurance).any() or costs.has_prizes:
        # With optional targets the bounds include prizes, which no endurance limits.
        return None
    total = total_bound(costs)
    if total > costs.endurance.sum():
        return (
            f"together they need at least {total:.6g} s (certified bound) but the "
            f"endurances sum to {costs.endurance.sum():.6g} s"
        )
    span = makespan_bound(costs)
    if span > costs.endurance.max():
        return (
            f"some route must last at least {span:.6g} s (certified bound) but the "
            f"largest endurance is {costs.endurance.max():.6g} s"
        )
    return None


def lower_bound(problem: Problem) -> float:
    """Certified lower bound on the optimum of ``problem.objective`` over all capabilities:
    the best of the LP bound with cuts and the combinatorial bounds (:func:`best_bound`).

    Raises
    ------
    AssignmentError
        As :func:`workers.assignment.split.split`.
    """
    costs = [sub_costs(problem, s) for s in split(problem)]
    return best_bound(costs, problem.objective)[0]


def objective_bound(costs: list[SubCosts], objective: str) -> float:
    """Certified bound on ``objective`` from the sub-problems' costs: summed total-time
    bounds, or the largest makespan bound. Without constraints, :func:`certified_bound`
    summed, exactly."""
    if objective == "makespan":
        return max((makespan_bound(c) for c in costs), default=0.0)
    return float(sum(total_bound(c) for c in costs))


def paper_lower_bound(problem: Problem) -> float:
    """The paper's ``f^a``: Algorithm 1 (extended Prim) summed over capabilities. Not
    certified with asymmetric costs (see the module docstring).

    Raises
    ------
    AssignmentError
        As :func:`workers.assignment.split.split`.
    """
    return float(sum(prim_bound(sub_costs(problem, s)) for s in split(problem)))


LP_TIME_LIMIT = 20.0
"""Seconds of pricing and separation per sub-problem before the LP bound stops (it stays
certified when stopped early, only less tight)."""


def total_bound_method(costs: SubCosts, time_limit: float = LP_TIME_LIMIT) -> tuple[float, str]:
    """The best certified bound on the total time of one sub-problem and its name:
    ``"lp_cuts"`` (:func:`workers.assignment.lp_bound.lp_bound`), ``"arborescence"`` or
    ``"assignment"`` (each plus :func:`mission_extra`), ``"none"`` without targets."""
    if costs.n == 0:
        return 0.0, "none"
    if costs.has_prizes:
        # The LP covers every target; with optional ones the skip arcs keep it certified.
        return prize_bound(costs), "prize_skip_arcs"
    extra = mission_extra(costs)
    candidates = [
        (arborescence_bound(costs) + extra, "arborescence"),
        (assignment_bound(costs) + extra, "assignment"),
    ]
    lp = lp_bound(costs, time_limit=time_limit)
    if lp is not None:
        candidates.insert(0, (lp.value, "lp_cuts"))
    # max() keeps the first of equal values: the LP, the strongest in theory.
    return max(candidates, key=lambda c: c[0])


def makespan_bound_method(
    costs: SubCosts, total: tuple[float, str] | None = None
) -> tuple[float, str]:
    """Certified makespan bound of one sub-problem and its name: the longest single-target
    route (``"single_route"``) or the best total-time bound shared over the ``|R_q|``
    vehicles (its own name)."""
    if costs.n == 0:
        return 0.0, "none"
    value, method = total if total is not None else total_bound_method(costs)
    # Only a required target must be on some route, finished no earlier than its vehicle's
    # release plus the shortest chain of legs through it.
    alone = costs.visit_bound() + costs.release[:, None]
    required = ~np.isfinite(costs.prize)
    single = float(alone.min(axis=0)[required].max()) if required.any() else 0.0
    return (single, "single_route") if single > value / costs.m else (value / costs.m, method)


def best_bound(costs: list[SubCosts], objective: str) -> tuple[float, str]:
    """Certified bound on ``objective`` over all sub-problems and how it was obtained.

    Total time: the sum of each sub-problem's best bound; the name is that of the
    largest term, or the distinct names joined by ``+`` in decreasing order of their share
    (e.g. ``"lp_cuts+assignment"``). Makespan: the largest sub-problem bound and its name.
    """
    if not costs:
        return 0.0, "none"
    if objective == "makespan":
        return max((makespan_bound_method(c) for c in costs), key=lambda c: c[0])
    parts = [total_bound_method(c) for c in costs]
    share: dict[str, float] = {}
    for value, method in parts:
        if method != "none":
            share[method] = share.get(method, 0.0) + value
    names = sorted(share, key=lambda k: -share[k])
    return float(sum(v for v, _ in parts)), "+".join(names) or "none"
