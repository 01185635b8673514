"""GTAA, the paper's greedy baseline (Section 7): "vehicles always move towards the nearest
target".

Reading adopted here: within each sub-problem, repeatedly commit the pair (vehicle at the
current *end* of its route, unassigned target) with the least travel time, append the target
to that vehicle's route and move the vehicle's end there. Unlike DTAA's auction (which bids
from every node already in ``o_j``, eq. 7) a vehicle only ever bids from where it currently
is, and routes are built in visiting order, so no ordering step follows. Ties go to the lowest
target index, then the lowest vehicle index.
"""

from __future__ import annotations

import numpy as np

from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, sub_costs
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


def solve_greedy(problem: Problem, subs: list[SubProblem]) -> list[list[int]]:
    """Greedy routes per fleet vehicle (global target indices)."""
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    for sub in subs:
        if not sub.targets:
            continue
        for v, route in enumerate(greedy_routes(sub_costs(problem, sub))):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes
