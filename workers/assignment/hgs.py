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

With mission constraints (:func:`constrained_routes`) the model changes only where it must:
each vehicle gets its own end depot (its recovery point; an open route's end depot is reached
at no cost), clients carry their service durations, and a vehicle type's ``shift_duration``
is its endurance. Durations are scaled *up* (ceil) and the limit *down* (floor), so a route
PyVRP deems feasible is feasible in float seconds too; distances, hence the objective PyVRP
minimises, stay rounded to nearest. The warm start is the insertion auction DTAA then runs.
The makespan is minimised by bisection on a common route-duration limit ``L`` (each vehicle's
limit ``min(endurance, L)``): start from the total-time solution (makespan ``hi``) and the
certified makespan bound (``lo``), halve ``[lo, hi]`` up to ``MAKESPAN_STEPS`` times, each
step a PyVRP run warm-started from the best routes so far, keep ``hi`` at the best makespan
found and stop once ``hi - lo <= MAKESPAN_GAP * hi``. PyVRP failing at ``L`` is no proof that
``L`` is infeasible, so this is a heuristic; among routes of similar makespan it prefers the
smaller total time, because every step minimises the total time under the limit. With several
capabilities the sub-problems not setting the overall makespan are re-solved once more for
the least total time within it (a tenth of the time limit is kept for that).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from driftfleet.workers.assignment.bounds import makespan_bound
from driftfleet.workers.assignment.dtaa import centralised_assignment, order_assignment
from driftfleet.workers.assignment.insertion import insertion_routes
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, infeasible, sub_costs
from driftfleet.workers.errors import AssignmentError

if TYPE_CHECKING:
    import pyvrp

SCALE_TOP = 10_000_000
PROHIBITIVE = 10**12  # beats any sum of finite scaled legs, far below int64 overflow
DEFAULT_TIME_LIMIT = 2.0
# Upper bounds of the options, so that one job cannot hold a worker for hours.
MAX_TIME_LIMIT = 3600.0
MAX_ITERATIONS = 10_000_000
MAX_NEIGHBOURS = 1_000
MAKESPAN_STEPS = 8
"""Bisection steps on the route-duration limit for the makespan (each one PyVRP run)."""
MAKESPAN_GAP = 0.005
"""Bisection stops once the limit is known to within this fraction of the best makespan."""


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
    import pyvrp  # PyVRP loads with the first HGS job, not with every solve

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


def _scaled(
    times: np.ndarray, scale: float, rounding: Callable[[np.ndarray], np.ndarray] = np.rint
) -> np.ndarray:
    out = np.full(times.shape, PROHIBITIVE, dtype=np.int64)
    ok = np.isfinite(times)
    out[ok] = rounding(times[ok] * scale).astype(np.int64)
    return out


def build_constrained_data(costs: SubCosts, limit: float = np.inf) -> pyvrp.ProblemData:
    """The PyVRP instance of one sub-problem with service durations, one end depot per
    vehicle and shift durations ``min(endurance, limit)`` (module docstring)."""
    import pyvrp

    n, mq = costs.n, costs.m
    finite = np.concatenate(
        [costs.start.ravel(), costs.between.ravel(), costs.end.ravel(), costs.service]
    )
    finite = finite[np.isfinite(finite)]
    top = float(finite.max()) if finite.size else 1.0
    scale = SCALE_TOP / top if top > 0 else 1.0
    size = 2 * mq + n  # start depots, end depots, clients
    c0 = 2 * mq
    distances: list[Any] = []
    durations: list[Any] = []
    for p in range(costs.between.shape[0]):
        for rounding, out in ((np.rint, distances), (np.ceil, durations)):
            mat = np.full((size, size), PROHIBITIVE, dtype=np.int64)
            np.fill_diagonal(mat, 0)
            mat[:mq, c0:] = _scaled(costs.start, scale, rounding)
            mat[c0:, c0:] = _scaled(costs.between[p], scale, rounding)
            mat[c0:, mq:c0] = _scaled(costs.end.T, scale, rounding)  # client j -> end of v
            mat[np.arange(mq), mq + np.arange(mq)] = 0  # an unused vehicle goes nowhere
            out.append(mat)
    locations = [pyvrp.Location(0.0, 0.0) for _ in range(size)]
    depots = [pyvrp.Depot(location=k) for k in range(2 * mq)]
    service = np.ceil(costs.service * scale).astype(np.int64)
    clients = [pyvrp.Client(location=c0 + j, service_duration=int(service[j])) for j in range(n)]
    shift = np.minimum(costs.endurance, limit)
    vehicle_types = [
        pyvrp.VehicleType(
            num_available=1,
            start_depot=v,
            end_depot=mq + v,
            profile=int(costs.profile[v]),
            shift_duration=(
                int(np.floor(shift[v] * scale)) if np.isfinite(shift[v]) else _NO_LIMIT
            ),
        )
        for v in range(mq)
    ]
    return pyvrp.ProblemData(locations, clients, depots, vehicle_types, distances, durations)


_NO_LIMIT = int(np.iinfo(np.int64).max)


def hgs_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    report: Callable[[float], None] | None = None,
) -> tuple[list[list[int]], int]:
    """Solve one sub-problem with PyVRP; local routes and the iterations run."""
    data, _ = build_data(costs)
    start = None
    if params.warm_start:
        start = order_assignment(costs, centralised_assignment(costs))
    best, iterations = _run(data, costs, params, seed, time_limit, start, report)
    if not best.is_complete():
        raise AssignmentError("hgs: PyVRP found no solution visiting every target", ("targets",))
    return _local_routes(best, costs.m), iterations


def _local_routes(best: pyvrp.Solution, mq: int) -> list[list[int]]:
    routes: list[list[int]] = [[] for _ in range(mq)]
    for route in best.routes():
        routes[route.vehicle_type()] = [a.idx for a in route if a.is_client()]
    return routes


def _run(
    data: pyvrp.ProblemData,
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    start: list[list[int]] | None,
    report: Callable[[float], None] | None,
) -> tuple[pyvrp.Solution, int]:
    import pyvrp
    from pyvrp.search import NeighbourhoodParams
    from pyvrp.stop import MaxIterations, MaxRuntime

    n = costs.n
    init = None
    if start is not None:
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
    return result.best, int(result.num_iterations)


def limited_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    limit: float,
    start: list[list[int]] | None,
    report: Callable[[float], None] | None = None,
) -> tuple[list[list[int]] | None, int]:
    """One PyVRP run minimising the total time with every route within ``min(endurance,
    limit)``; local routes (``None`` if PyVRP found none feasible) and the iterations."""
    from pyvrp.exceptions import PenaltyBoundWarning

    data = build_constrained_data(costs, limit)
    with warnings.catch_warnings():
        # Bisection probes limits that may well be infeasible; PyVRP's warning that its
        # penalties hit their bound says just that, and the answer below reports it.
        warnings.simplefilter("ignore", PenaltyBoundWarning)
        best, iterations = _run(data, costs, params, seed, time_limit, start, report)
    if not (best.is_complete() and best.is_feasible()):
        return None, iterations
    return _local_routes(best, costs.m), iterations


def longest(costs: SubCosts, routes: list[list[int]]) -> float:
    """The longest route duration of ``routes`` (local indices)."""
    return max(costs.route_duration(v, r) for v, r in enumerate(routes))


def _total(costs: SubCosts, routes: list[list[int]]) -> float:
    return sum(costs.route_duration(v, r) for v, r in enumerate(routes))


def constrained_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    objective: str,
    report: Callable[[float], None] | None = None,
) -> tuple[list[list[int]] | None, int]:
    """Solve one sub-problem with mission constraints (module docstring); local routes, or
    ``None`` when PyVRP found no routes within the endurances, and the iterations run."""
    runs = 1 + (MAKESPAN_STEPS if objective == "makespan" else 0)
    share = time_limit / runs
    start = None
    if params.warm_start:
        grown, left = insertion_routes(costs, objective)
        start = grown if not left else None
    done = [0]

    def attempt(limit: float, start: list[list[int]] | None) -> tuple[list[list[int]] | None, int]:
        def step(f: float) -> None:
            if report is not None:
                report(min(1.0, (done[0] + f) / runs))

        out = limited_routes(costs, params, seed, share, limit, start, step)
        done[0] += 1
        return out

    routes, iterations = attempt(np.inf, start)
    if routes is None or objective != "makespan":
        return routes, iterations
    hi = longest(costs, routes)
    lo = makespan_bound(costs)
    for _ in range(MAKESPAN_STEPS):
        if hi - lo <= MAKESPAN_GAP * hi:
            break
        limit = 0.5 * (lo + hi)
        found, iters = attempt(limit, routes)
        iterations += iters
        if found is None:
            lo = limit
            continue
        span = longest(costs, found)
        if span < hi:
            routes, hi = found, span
        else:  # found within the limit by PyVRP's integers, not better in float seconds
            lo = limit
    return routes, iterations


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
    InfeasibleError
        If with endurances PyVRP finds no feasible solution.
    """
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    work = [s for s in subs if s.targets]
    total = sum(len(s.targets) for s in work)
    # With several capabilities, the makespan keeps one more run per sub-problem to lower
    # its total time under the common makespan (see _share_makespan).
    polish = problem.objective == "makespan" and len(work) > 1
    runs = 1 + MAKESPAN_STEPS
    budget = params.time_limit * (runs / (runs + 1) if polish else 1.0)
    done = 0
    iterations = 0
    solved: list[tuple[SubProblem, SubCosts, list[list[int]]]] = []
    for sub in work:
        share = len(sub.targets) / total
        base = done / total

        def report(f: float, base: float = base, share: float = share) -> None:
            if progress is not None:
                progress(min(1.0, base + share * f))

        costs = sub_costs(problem, sub)
        if problem.constrained:
            found, iters = constrained_routes(
                costs, params, seed, budget * share, problem.objective, report
            )
            if found is None:
                raise infeasible(
                    problem,
                    sub,
                    list(range(costs.n)),
                    "PyVRP found no assignment of them within the vehicles' endurances",
                )
            local = found
        else:
            local, iters = hgs_routes(costs, params, seed, params.time_limit * share, report)
        iterations += iters
        done += len(sub.targets)
        solved.append((sub, costs, local))
    if polish:
        iterations += _share_makespan(solved, params, seed, (params.time_limit - budget) / total)
    for sub, _, local in solved:
        for v, route in enumerate(local):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes, iterations


def _share_makespan(
    solved: list[tuple[SubProblem, SubCosts, list[list[int]]]],
    params: HGSParams,
    seed: int,
    seconds_per_target: float,
) -> int:
    # The overall makespan is the largest sub-problem's; the others need not be as short as
    # they can be, only within it: re-solve them for the least total time under that
    # makespan, from their routes, and keep what is better (as exact breaks ties).
    span = max(longest(costs, local) for _, costs, local in solved)
    iterations = 0
    for i, (sub, costs, local) in enumerate(solved):
        if longest(costs, local) >= span:
            continue
        found, iters = limited_routes(
            costs, params, seed, seconds_per_target * len(sub.targets), span, local
        )
        iterations += iters
        if found is not None and _total(costs, found) < _total(costs, local):
            solved[i] = (sub, costs, found)
    return iterations
