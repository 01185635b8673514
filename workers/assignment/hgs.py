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

In time (legs as functions of their departure, a time-varying current) PyVRP optimises a
static surrogate, the lower envelope of the leg functions (the problem's ``times``), through
the scheduled model above. The surrogate is a relaxation: every leg is at least as quick as in
time at any departure, so routes feasible in time stay feasible for PyVRP (the warm start
is) and PyVRP's windows and limits only err on the optimistic side. Every candidate is then
scored chained in time (the float check of windows and endurances included); the insertion
auction's routes, built in time, are always a candidate; and the answer is improved in time
by the moves of :mod:`workers.assignment.route_search` until no move helps (within the time
limit, which PyVRP and the local search share; without a clock under ``max_iterations``).
Then (:func:`in_time_routes`) PyVRP runs again on the legs as they are at the departures of
the best routes so far, warm-started from them, while that improves them in time.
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
from driftfleet.workers.assignment.route_search import (
    departure_surrogate,
    improve_routes,
    repair_routes,
)
from driftfleet.workers.assignment.scheduled_insertion import scheduled_insertion_routes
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
PRIZE_WEIGHT = 1000.0
"""How much more prizes count than durations in PyVRP runs under a makespan limit."""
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


def build_scheduled_data(
    costs: SubCosts, limit: float = np.inf, weight: float = 1.0
) -> pyvrp.ProblemData:
    """The PyVRP instance of one sub-problem with time windows, release times and prizes
    (see :func:`scheduled_routes`); every route must finish by ``limit``, prizes count
    ``weight`` times."""
    import pyvrp

    n, mq = costs.n, costs.m
    finite = np.concatenate(
        [costs.start.ravel(), costs.between.ravel(), costs.end.ravel(), costs.service]
    )
    finite = finite[np.isfinite(finite)]
    top = float(finite.max()) if finite.size else 1.0
    scale = SCALE_TOP / top if top > 0 else 1.0
    size = 2 * mq + n
    c0 = 2 * mq
    durations: list[Any] = []
    for p in range(costs.between.shape[0]):
        mat = np.full((size, size), PROHIBITIVE, dtype=np.int64)
        np.fill_diagonal(mat, 0)
        mat[:mq, c0:] = _scaled(costs.start, scale, np.ceil)
        mat[c0:, c0:] = _scaled(costs.between[p], scale, np.ceil)
        mat[c0:, mq:c0] = _scaled(costs.end.T, scale, np.ceil)
        mat[np.arange(mq), mq + np.arange(mq)] = 0
        durations.append(mat)
    # The cost is the duration alone (unit_distance_cost 0), so distances are never read.
    distances: list[Any] = [np.zeros((size, size), dtype=np.int64) for _ in durations]
    locations = [pyvrp.Location(0.0, 0.0) for _ in range(size)]
    depots = [pyvrp.Depot(location=k) for k in range(2 * mq)]
    service = np.ceil(costs.service * scale).astype(np.int64)
    early = np.ceil(np.maximum(costs.earliest, 0.0) * scale).astype(np.int64)
    clients = []
    for j in range(n):
        late = _floor(costs.latest[j], scale)
        optional = bool(np.isfinite(costs.prize[j]))
        clients.append(
            pyvrp.Client(
                location=c0 + j,
                service_duration=int(service[j]),
                # A window narrower than one unit rounds to an empty one; PyVRP needs it
                # non-empty (the float check of the routes has the last word).
                tw_early=min(int(early[j]), late),
                tw_late=late,
                # A prize beyond any route's cost is as good as required; the cap keeps the
                # objective's integers far from overflow.
                prize=(
                    int(min(np.rint(costs.prize[j] * scale * weight), PROHIBITIVE))
                    if optional
                    else 0
                ),
                required=not optional,
            )
        )
    release = np.ceil(costs.release * scale).astype(np.int64)
    vehicle_types = []
    for v in range(mq):
        shift = costs.endurance[v]
        # The start is rounded up, so a duration can lose up to one unit: take it off the
        # limit, keeping PyVRP-feasible feasible in seconds.
        limit_int = _floor(shift, scale) - (1 if release[v] else 0)
        vehicle_types.append(
            pyvrp.VehicleType(
                num_available=1,
                start_depot=v,
                end_depot=mq + v,
                profile=int(costs.profile[v]),
                tw_early=int(release[v]),
                start_late=int(release[v]),
                tw_late=_floor(limit, scale),
                shift_duration=max(0, limit_int) if np.isfinite(shift) else _NO_LIMIT,
                unit_distance_cost=0,
                unit_duration_cost=1,
            )
        )
    return pyvrp.ProblemData(locations, clients, depots, vehicle_types, distances, durations)


def _floor(value: float, scale: float) -> int:
    return int(np.floor(value * scale)) if np.isfinite(value) else _NO_LIMIT


def _meets_schedule(costs: SubCosts, routes: list[list[int]]) -> bool:
    # Rounding keeps PyVRP-feasible feasible in seconds except for windows narrower than one
    # integer unit; the float schedule decides.
    for v, route in enumerate(routes):
        plan = costs.schedule(v, route)
        if not plan.feasible or plan.duration > costs.endurance[v] * (1 + 1e-9):
            return False
    return True


def _lost(costs: SubCosts, routes: list[list[int]]) -> float:
    seen = {t for r in routes for t in r}
    return float(sum(costs.prize[j] for j in range(costs.n) if j not in seen))


def _scheduled_value(costs: SubCosts, routes: list[list[int]], objective: str) -> float:
    # The sub-problem's share of the objective in float seconds: durations (or the latest
    # finish) plus the prizes of the targets left out.
    lost = _lost(costs, routes)
    if objective == "makespan":
        return max(costs.finish(v, r) for v, r in enumerate(routes)) + lost
    return _total(costs, routes) + lost


def scheduled_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    objective: str,
    report: Callable[[float], None] | None = None,
    initial: list[list[int]] | None = None,
) -> tuple[list[list[int]] | None, int]:
    """Solve one sub-problem with time windows, release times or prizes through PyVRP's own
    client time windows, vehicle shifts and prize-collecting clients; local routes (``None``
    when PyVRP found no feasible ones) and the iterations run.

    Each client carries its window (``tw_early`` rounded up, ``tw_late`` down), service
    duration (up) and, if optional, ``required=False`` with its prize; each vehicle type
    starts exactly at its release time (``tw_early = start_late``, rounded up), its
    ``shift_duration`` is its endurance (down, less one unit for the rounded start), and its
    cost is the route duration (``unit_duration_cost=1``, ``unit_distance_cost=0``), waits
    included, so PyVRP minimises total time plus uncollected prizes, as the objective does.
    Every integer is an upper bound of its float time and every limit a lower bound, so a
    PyVRP-feasible solution meets every window in seconds. For the makespan the routes' common
    finish limit (the vehicle types' ``tw_late``) is bisected as in :func:`constrained_routes`,
    keeping the routes of least makespan plus lost prizes; under a limit the objective is the
    limit plus the prizes lost, so those runs weigh prizes ``PRIZE_WEIGHT`` times (collect
    first, then shorten), and one more run without a limit starts the search from the
    routes collecting the most.
    """
    runs = 1 + (MAKESPAN_STEPS + 1 if objective == "makespan" else 0)
    share = time_limit / runs
    grown = initial  # given routes (in time: the best so far) start the search
    if grown is None and (params.warm_start or costs.time_dependent):
        # In time the insertion auction's routes (built in time) are always a candidate:
        # PyVRP's routes on the surrogate may miss a window once chained in time.
        auction, _, left = scheduled_insertion_routes(costs, objective)
        grown = auction if not left else None
    start = grown if params.warm_start or initial is not None else None
    done = [0]

    def attempt(
        limit: float, start: list[list[int]] | None, weight: float = 1.0
    ) -> tuple[list[list[int]] | None, int]:
        def step(f: float) -> None:
            if report is not None:
                report(min(1.0, (done[0] + f) / runs))

        from pyvrp.exceptions import PenaltyBoundWarning

        data = build_scheduled_data(costs, limit, weight)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PenaltyBoundWarning)
            best, iters = _run(data, costs, params, seed, share, start, step)
        done[0] += 1
        if not (best.is_complete() and best.is_feasible()):
            return None, iters
        found = _local_routes(best, costs.m)
        if not _meets_schedule(costs, found):
            # In time PyVRP's optimistic surrogate may miss a window: repair in time.
            return (repair_routes(costs, found) if costs.time_dependent else None), iters
        return found, iters

    routes, iterations = attempt(np.inf, start)
    if grown is not None and (
        routes is None
        or _scheduled_value(costs, grown, objective) < _scheduled_value(costs, routes, objective)
    ):
        routes = grown  # PyVRP's integers can rank two close solutions the other way
    if routes is None or objective != "makespan":
        return routes, iterations
    best = _scheduled_value(costs, routes, objective)
    collect = routes  # the bisection's upper end: routes collecting the most prize
    if costs.has_prizes:
        found, iters = attempt(np.inf, None, PRIZE_WEIGHT)
        iterations += iters
        if found is not None:
            collect = found
            if _scheduled_value(costs, found, objective) < best:
                routes, best = found, _scheduled_value(costs, found, objective)
    hi = max(costs.finish(v, r) for v, r in enumerate(collect))
    most = _lost(costs, collect)
    lo = makespan_bound(costs)
    for _ in range(MAKESPAN_STEPS):
        if hi - lo <= MAKESPAN_GAP * max(hi, 1e-9):
            break
        limit = 0.5 * (lo + hi)
        found, iters = attempt(limit, None, PRIZE_WEIGHT)
        iterations += iters
        if found is None:
            lo = limit
            continue
        value = _scheduled_value(costs, found, objective)
        if value < best:
            routes, best = found, value
        # Shorten while nothing more is lost; every probe's routes are candidates anyway.
        if _lost(costs, found) <= most:
            hi = min(limit, max(costs.finish(v, r) for v, r in enumerate(found)))
        else:
            lo = limit
    return routes, iterations


SURROGATE_ROUNDS = 3
"""PyVRP runs per sub-problem in time: on the lower envelope, then on the legs at the
departures of the best routes so far (:func:`in_time_routes`)."""


def in_time_routes(
    costs: SubCosts,
    params: HGSParams,
    seed: int,
    time_limit: float,
    objective: str,
    report: Callable[[float], None] | None = None,
) -> tuple[list[list[int]] | None, int]:
    """Solve one sub-problem whose legs are functions of their departure time (module
    docstring): :func:`scheduled_routes` on the lower envelope, scored in time; then up to
    ``SURROGATE_ROUNDS - 1`` more runs on the surrogate whose legs take their time at the
    departures of the best routes so far (:func:`workers.assignment.route_search.
    departure_surrogate`), warm-started from them, while that helps; every answer repaired
    and improved in time by :mod:`workers.assignment.route_search`. Local routes (``None``
    when nothing feasible was found) and the iterations run."""
    # Each round: half its share of the time limit to PyVRP, the rest (at most) to the local
    # search; with max_iterations there is no clock and the result is deterministic.
    share = time_limit / (2 * SURROGATE_ROUNDS)
    t0 = time.perf_counter()

    def deadline(k: int) -> float | None:
        if params.max_iterations is not None:
            return None
        return t0 + (k + 1) * time_limit / SURROGATE_ROUNDS

    def step(k: int) -> Callable[[float], None]:
        return lambda f: report(min(1.0, (k + f) / SURROGATE_ROUNDS)) if report else None

    best, iterations = scheduled_routes(costs, params, seed, share, objective, step(0))
    if best is None:
        return None, iterations
    best = improve_routes(costs, best, objective, deadline=deadline(0))
    value = _scheduled_value(costs, best, objective)
    for k in range(1, SURROGATE_ROUNDS):
        surrogate = departure_surrogate(costs, best)
        found, iters = scheduled_routes(surrogate, params, seed, share, objective, step(k), best)
        iterations += iters
        if found is not None and not _meets_schedule(costs, found):
            found = repair_routes(costs, found)
        if found is None:
            break
        found = improve_routes(costs, found, objective, deadline=deadline(k))
        found_value = _scheduled_value(costs, found, objective)
        if not found_value < value - 1e-9 * max(1.0, value):
            break
        best, value = found, found_value
    return best, iterations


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
            solver = scheduled_routes if problem.scheduled else constrained_routes
            solver = in_time_routes if problem.time_dependent else solver
            found, iters = solver(costs, params, seed, budget * share, problem.objective, report)
            if found is None:
                raise infeasible(
                    problem,
                    sub,
                    list(range(costs.n)),
                    "PyVRP found no assignment of them within the vehicles' endurances (and "
                    "time windows)",
                )
            local = found
        else:
            local, iters = hgs_routes(costs, params, seed, params.time_limit * share, report)
        iterations += iters
        done += len(sub.targets)
        solved.append((sub, costs, local))
    if polish and problem.scheduled:
        iterations += _share_scheduled_makespan(
            solved, params, seed, (params.time_limit - budget) / total
        )
    elif polish:
        iterations += _share_makespan(solved, params, seed, (params.time_limit - budget) / total)
    if problem.time_dependent and polish:
        # The polish ran PyVRP on the lower envelope again: improve its answers in time.
        seconds = params.time_limit - budget
        deadline = None if params.max_iterations is not None else time.perf_counter() + seconds
        solved = [
            (sub, costs, improve_routes(costs, local, problem.objective, deadline=deadline))
            for sub, costs, local in solved
        ]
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


def _share_scheduled_makespan(
    solved: list[tuple[SubProblem, SubCosts, list[list[int]]]],
    params: HGSParams,
    seed: int,
    seconds_per_target: float,
) -> int:
    # With prizes, each capability's own best (its latest finish plus its lost prizes) is not
    # the fleet's: under the overall makespan a capability that finishes earlier may as well
    # collect more prizes. Re-solve those for the most prize (then the least total time)
    # within that makespan, from their routes, and keep what is better.
    def lost(costs: SubCosts, routes: list[list[int]]) -> float:
        seen = {t for r in routes for t in r}
        return float(sum(costs.prize[j] for j in range(costs.n) if j not in seen))

    def span_of(costs: SubCosts, routes: list[list[int]]) -> float:
        return max(costs.finish(v, r) for v, r in enumerate(routes))

    from pyvrp.exceptions import PenaltyBoundWarning

    span = max(span_of(costs, local) for _, costs, local in solved)
    iterations = 0
    for i, (sub, costs, local) in enumerate(solved):
        if span_of(costs, local) >= span or not costs.has_prizes:
            continue
        data = build_scheduled_data(costs, span, PRIZE_WEIGHT)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PenaltyBoundWarning)
            best, iters = _run(
                data, costs, params, seed, seconds_per_target * len(sub.targets), local, None
            )
        iterations += iters
        if not (best.is_complete() and best.is_feasible()):
            continue
        found = _local_routes(best, costs.m)
        if not _meets_schedule(costs, found):
            continue
        key = (lost(costs, found), _total(costs, found))
        if span_of(costs, found) <= span and key < (lost(costs, local), _total(costs, local)):
            solved[i] = (sub, costs, found)
    return iterations
