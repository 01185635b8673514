"""PyVRP (iterated local search, the successor of its HGS) on each sub-problem.

Modelling of one sub-problem as a PyVRP instance:

* locations ``0..mq-1`` are the vehicles' start depots, location ``mq`` one shared end depot,
  then one client per target;
* one vehicle type per vehicle (``num_available=1``, ``start_depot=v``, ``end_depot=mq``, the
  PyVRP routing profile of its speed profile) so every vehicle leaves from its own start;
* every edge into the end depot costs 0, which makes the routes open as eq. (2) requires;
  edges into a start depot or out of the end depot are never useful and get a prohibitive
  cost;
* times are scaled to integers so that the largest finite time maps to ``SCALE_TOP``; the
  objective is recomputed in float seconds from the routes, so scaling only limits how finely
  PyVRP can tell two solutions apart (about 1e-7 relative);
* neighbourhoods use ``symmetric_proximity=False`` because drift makes ``t(i, j) != t(j, i)``;
* stopping: ``MaxRuntime(time_limit)`` split over sub-problems in proportion to their size, or
  ``MaxIterations(max_iterations)`` when given, which is the deterministic choice (a time limit
  makes the iteration count, hence the result, depend on machine load);
* ``warm_start`` starts from the centralised DTAA solution (equal to DTAA's on a connected
  network, and available even when the radio network is not), so HGS never does worse than it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyvrp
from pyvrp.search import NeighbourhoodParams
from pyvrp.stop import MaxIterations, MaxRuntime

from driftfleet.workers.assignment.dtaa import centralised_assignment, order_assignment
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, sub_costs
from driftfleet.workers.errors import AssignmentError

SCALE_TOP = 10_000_000
PROHIBITIVE = 10**12  # beats any sum of finite scaled legs, far below int64 overflow
DEFAULT_TIME_LIMIT = 2.0
# Upper bounds of the options, so that one job cannot hold a worker for hours.
MAX_TIME_LIMIT = 3600.0
MAX_ITERATIONS = 10_000_000
MAX_NEIGHBOURS = 1_000


@dataclass(frozen=True)
class HGSParams:
    """PyVRP settings.

    Raises
    ------
    AssignmentError
        Path ``("options", name)`` for an out-of-range setting.
    """

    time_limit: float = DEFAULT_TIME_LIMIT
    max_iterations: int | None = None
    warm_start: bool = True
    num_neighbours: int = 40

    def __post_init__(self) -> None:
        if not 0 < self.time_limit <= MAX_TIME_LIMIT:
            raise AssignmentError(
                f"time_limit must be positive and at most {MAX_TIME_LIMIT:g} s, got "
                f"{self.time_limit}",
                ("options", "time_limit"),
            )
        if self.max_iterations is not None and not 0 <= self.max_iterations <= MAX_ITERATIONS:
            raise AssignmentError(
                f"max_iterations must be between 0 and {MAX_ITERATIONS}, got {self.max_iterations}",
                ("options", "max_iterations"),
            )
        if not 1 <= self.num_neighbours <= MAX_NEIGHBOURS:
            raise AssignmentError(
                f"num_neighbours must be between 1 and {MAX_NEIGHBOURS}, got {self.num_neighbours}",
                ("options", "num_neighbours"),
            )


class _ReportingStop:
    """Wraps a PyVRP stopping criterion to report progress by elapsed time or iterations."""

    def __init__(
        self,
        inner: Callable[[int], bool],
        fraction: Callable[[int, float], float],
        report: Callable[[float], None] | None,
    ) -> None:
        self._inner = inner
        self._fraction = fraction
        self._report = report
        self._calls = 0
        self._t0 = time.perf_counter()
        self._last = 0.0

    def __call__(self, best_cost: int) -> bool:
        self._calls += 1
        now = time.perf_counter()
        if self._report is not None and now - self._last > 0.1:
            self._last = now
            self._report(self._fraction(self._calls, now - self._t0))
        return self._inner(best_cost)


def build_data(costs: SubCosts) -> tuple[pyvrp.ProblemData, float]:
    """The PyVRP instance of one sub-problem and the seconds-to-integer scale factor."""
    n, mq = costs.n, costs.m
    finite = np.concatenate([costs.start.ravel(), costs.between.ravel()])
    finite = finite[np.isfinite(finite)]
    top = float(finite.max()) if finite.size else 1.0
    scale = SCALE_TOP / top if top > 0 else 1.0
    size = mq + 1 + n
    matrices: list[Any] = []  # PyVRP's stubs type these loosely
    for p in range(costs.between.shape[0]):
        mat = np.full((size, size), PROHIBITIVE, dtype=np.int64)
        np.fill_diagonal(mat, 0)
        # Start rows for vehicles of other profiles are never used by this profile's vehicles.
        mat[:mq, mq + 1 :] = _scaled(costs.start, scale)
        mat[mq + 1 :, mq + 1 :] = _scaled(costs.between[p], scale)
        mat[:mq, mq] = 0
        mat[mq + 1 :, mq] = 0
        matrices.append(mat)
    locations = [pyvrp.Location(0.0, 0.0) for _ in range(size)]
    depots = [pyvrp.Depot(location=k) for k in range(mq + 1)]
    clients = [pyvrp.Client(location=mq + 1 + j) for j in range(n)]
    vehicle_types = [
        pyvrp.VehicleType(
            num_available=1, start_depot=v, end_depot=mq, profile=int(costs.profile[v])
        )
        for v in range(mq)
    ]
    data = pyvrp.ProblemData(locations, clients, depots, vehicle_types, matrices, matrices)
    return data, scale


def _scaled(times: np.ndarray, scale: float) -> np.ndarray:
    out = np.full(times.shape, PROHIBITIVE, dtype=np.int64)
    ok = np.isfinite(times)
    out[ok] = np.rint(times[ok] * scale).astype(np.int64)
    return out


def hgs_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    report: Callable[[float], None] | None = None,
) -> tuple[list[list[int]], int]:
    """Solve one sub-problem with PyVRP; local routes and the iterations run."""
    n, mq = costs.n, costs.m
    data, _ = build_data(costs)
    init = None
    if params.warm_start:
        start = order_assignment(costs, centralised_assignment(costs))
        init = pyvrp.Solution(data, [pyvrp.Route(data, r, v) for v, r in enumerate(start) if r])
    limit = params.max_iterations
    inner: Callable[[int], bool] = MaxRuntime(time_limit) if limit is None else MaxIterations(limit)

    def fraction(calls: int, elapsed: float) -> float:
        done = elapsed / time_limit if limit is None else calls / max(1, limit)
        return min(1.0, done)

    solve_params = pyvrp.SolveParams(
        neighbourhood=NeighbourhoodParams(
            symmetric_proximity=False, num_neighbours=max(1, min(params.num_neighbours, n - 1))
        )
    )
    result = pyvrp.solve(
        data,
        stop=_ReportingStop(inner, fraction, report),
        seed=seed,
        collect_stats=False,
        display=False,
        params=solve_params,
        initial_solution=init,
    )
    best = result.best
    if not best.is_complete():
        raise AssignmentError("hgs: PyVRP found no solution visiting every target", ("targets",))
    routes: list[list[int]] = [[] for _ in range(mq)]
    for route in best.routes():
        routes[route.vehicle_type()] = [a.idx for a in route if a.is_client()]
    return routes, int(result.num_iterations)


def solve_hgs(
    problem: Problem,
    subs: list[SubProblem],
    params: HGSParams,
    seed: int,
    progress: Callable[[float], None] | None = None,
) -> tuple[list[list[int]], int]:
    """PyVRP routes per fleet vehicle and the iterations summed over sub-problems.

    The time limit is shared out in proportion to the number of targets per sub-problem.
    Sub-problems with a single vehicle or target are still handed to PyVRP, so ordering and
    assignment come from the same search.

    Raises
    ------
    AssignmentError
        If PyVRP finds no complete solution.
    """
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    work = [s for s in subs if s.targets]
    total = sum(len(s.targets) for s in work)
    done = 0
    iterations = 0
    for sub in work:
        share = len(sub.targets) / total
        base = done / total

        def report(f: float, base: float = base, share: float = share) -> None:
            if progress is not None:
                progress(min(1.0, base + share * f))

        local, iters = hgs_routes(
            sub_costs(problem, sub), params, seed, params.time_limit * share, report
        )
        iterations += iters
        done += len(sub.targets)
        for v, route in enumerate(local):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes, iterations
