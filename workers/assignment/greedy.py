"""GTAA, the paper's greedy baseline (Section 7): "vehicles always move towards the nearest
target".

Reading adopted here: within each sub-problem, repeatedly commit the pair (vehicle at the
current *end* of its route, unassigned target) with the least travel time, append the target
to that vehicle's route and move the vehicle's end there. Unlike DTAA's auction (which bids
from every node already in ``o_j``, eq. 7) a vehicle only ever bids from where it currently
is, and routes are built in visiting order, so no ordering step follows. Ties go to the lowest
target index, then the lowest vehicle index.

With mission constraints the rule extends naturally: the cost of appending target ``r`` is
its travel time plus its service time plus the change of the final leg to the recovery point
(``t(end, r) + s_r + t(r, home) - t(end, home)``), or, for the ``makespan`` objective, the
route's duration after the append (the vehicle that would finish earliest takes it); an
append that would exceed the vehicle's endurance is refused. Without constraints the paper's
rule runs unchanged.

With time windows, release times or prizes (:func:`scheduled_greedy_routes`) a vehicle's end
carries its clock: it sets off at its release time, an append arrives after the leg, waits
until the target's ``earliest`` and serves; an append arriving after the target's ``latest``
is refused. The cost of an append is the increase of the route's duration (travel, wait,
service, change of the final leg), or for the ``makespan`` the route's finish after it. The
cheapest append wins; if it would raise the objective by more than the target's prize (the
increase itself, or for the makespan how far the finish passes the current makespan) the
target is skipped for good instead. In time (legs as functions of their departure) each
append's leg is taken at the vehicle's clock: the nearest target is the one reached first.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, infeasible, sub_costs
from driftfleet.workers.errors import AssignmentError


def greedy_routes(costs: SubCosts) -> list[list[int]]:
    """Nearest-target greedy routes for one sub-problem, local indices.

    Raises
    ------
    AssignmentError
        If no vehicle end can reach any remaining target.
    """
    bid = costs.start.copy()  # (mq, nq): from each vehicle's current end
    free = np.ones(costs.n, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(costs.m)]
    for _ in range(costs.n):
        masked = np.where(free[None, :], bid, np.inf)
        r, v = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[v, r]):
            raise AssignmentError(
                "greedy: no vehicle can reach any of the remaining targets", ("targets",)
            )
        routes[int(v)].append(int(r))
        free[r] = False
        bid[v] = costs.vehicle_between(int(v))[r]
    return routes


def constrained_greedy_routes(costs: SubCosts, objective: str) -> tuple[list[list[int]], list[int]]:
    """Greedy with mission constraints (module docstring); local routes and the targets no
    vehicle could append within its endurance."""
    mq = costs.m
    bid = costs.start.copy()
    free = np.ones(costs.n, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(mq)]
    duration = np.zeros(mq)
    home = np.zeros(mq)  # final leg of each current route (0 while empty: it stays put)
    for _ in range(costs.n):
        after = duration[:, None] + bid + costs.service[None, :] + costs.end - home[:, None]
        key = after if objective == "makespan" else after - duration[:, None]
        ok = free[None, :] & (after <= costs.endurance[:, None])
        masked = np.where(ok, key, np.inf)
        rr, vv = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[vv, rr]):
            break
        v, r = int(vv), int(rr)
        routes[v].append(r)
        free[r] = False
        bid[v] = costs.vehicle_between(v)[r]
        duration[v] = costs.route_duration(v, routes[v])
        home[v] = costs.end[v, r]
    return routes, [int(j) for j in np.flatnonzero(free)]


def scheduled_greedy_routes(costs: SubCosts, objective: str) -> tuple[list[list[int]], list[int]]:
    """Greedy with windows, release times and prizes (module docstring); local routes and
    the required targets no vehicle could append."""
    mq = costs.m
    free = np.ones(costs.n, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(mq)]
    clock = costs.release.astype(float).copy()  # when each vehicle leaves its current end
    duration = np.zeros(mq)
    span = 0.0
    vehicles = np.arange(mq)[:, None]
    targets = np.arange(costs.n)[None, :]
    for _ in range(costs.n):
        ends = np.array([routes[v][-1] if routes[v] else costs.n + v for v in range(mq)])
        arrive = costs.arrival(vehicles, ends[:, None], targets, clock[:, None])
        leave = np.maximum(arrive, costs.earliest[None, :]) + costs.service[None, :]
        after = costs.end_arrival(vehicles, targets, leave) - costs.release[:, None]
        rise = after - duration[:, None]
        key = costs.release[:, None] + after if objective == "makespan" else rise
        ok = free[None, :] & (arrive <= costs.latest[None, :])
        ok &= after <= costs.endurance[:, None]
        masked = np.where(ok, key, np.inf)
        rr, vv = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[vv, rr]):
            break
        v, r = int(vv), int(rr)
        free[r] = False
        gain = max(0.0, float(masked[v, r]) - span) if objective == "makespan" else rise[v, r]
        if gain > costs.prize[r]:
            continue  # not worth its prize: skipped
        routes[v].append(r)
        clock[v] = leave[v, r]
        duration[v] = costs.route_duration(v, routes[v])
        span = max(span, float(costs.release[v] + duration[v]))
    left = [int(j) for j in np.flatnonzero(free) if not np.isfinite(costs.prize[j])]
    return routes, left


def solve_greedy(problem: Problem, subs: list[SubProblem]) -> list[list[int]]:
    """Greedy routes per fleet vehicle (global target indices).

    Raises
    ------
    InfeasibleError
        If with endurances some targets fit no vehicle's route.
    """
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    for sub in subs:
        if not sub.targets:
            continue
        costs = sub_costs(problem, sub)
        if problem.constrained:
            grow = scheduled_greedy_routes if problem.scheduled else constrained_greedy_routes
            local, left = grow(costs, problem.objective)
            if left:
                raise infeasible(
                    problem,
                    sub,
                    left,
                    "greedy found no vehicle whose endurance (and time windows) fits them (a "
                    "complete "
                    "assignment may still exist: try exact or hgs)",
                )
        else:
            local = greedy_routes(costs)
        for v, route in enumerate(local):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes
