"""The solve pipeline: scenario -> cost matrix (cached fields) -> assignment -> route GeoJSON.

It runs the same in an RQ worker, in the embedded executor and in the CLI; what differs is the
`Context`: where fields are cached, how progress is reported and whether field chunks may be
fanned out to other workers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from driftfleet.schemas.jobs import JobRequest
from driftfleet.schemas.result import GEO_UNITS, UNITS
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import assignment, cache, convert, geo, planning
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.datasets import DatasetStore
from driftfleet.workers.errors import (
    DeadlineExceededError,
    PlanningError,
    UnreachableError,
    timeout_message,
)
from driftfleet.workers.geojson import feature_collection

COST_MATRIX_SHARE = 0.5
"""Part of the progress bar given to path planning (the rest goes to the assignment)."""


class Fanout(Protocol):
    """Computes missing fields, possibly on other workers, and leaves them in the store."""

    def compute(
        self,
        planning_inputs: dict[str, Any],
        speed: float,
        points: np.ndarray,
        keys: Sequence[str],
        local: Callable[[np.ndarray, Sequence[str]], None],
    ) -> None: ...


@dataclass
class Context:
    """Where a job runs. ``deadline`` (time.monotonic) makes the job stop at its next progress
    report once passed: the embedded executor's threads cannot be killed, so jobs check.
    ``datasets`` holds the current datasets a scenario's ``dataset`` field may name."""

    store: cache.Store = field(default_factory=cache.MemoryStore)
    datasets: DatasetStore | None = None
    progress: Callable[[float], None] = lambda fraction: None
    fanout: Fanout | None = None
    deadline: float | None = None
    timeout_s: float | None = None

    def report(self, fraction: float) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise DeadlineExceededError(timeout_message(self.timeout_s))
        self.progress(fraction)


def finite_or_none(x: float) -> float | None:
    """Ratios are undefined when a bound is 0 (every target at a vehicle's start): null."""
    return float(x) if math.isfinite(x) else None


@dataclass
class PlanStats:
    fields_computed: int = 0
    fields_reused: int = 0
    graphs_built: int = 0
    seconds: float = 0.0


def planning_inputs(scenario: Scenario) -> dict[str, Any]:
    """Exactly what determines the stencil graph, as canonical wire dicts (the cache key).

    The frame joins only when it is not the default, so local scenarios keep their keys."""
    inputs = scenario.model_dump(mode="json", include={"region", "grid", "field", "obstacles"})
    if scenario.crs != "local" or scenario.origin is not None:
        inputs.update(crs=scenario.crs, origin=scenario.model_dump(mode="json")["origin"])
    return inputs


def build_graph_cached(inputs: dict[str, Any], spec: planning.PlanningSpec, speed: float,
                       store: cache.Store) -> tuple[planning.Planner, bool]:
    """The planner's graph for (spec, speed) and whether it had to be built.

    Looked up in this process first, then (stencil graphs) in the store, so other workers and
    later jobs load it instead of rebuilding the edge weights, and built and stored only when
    both miss. The any-angle planner has no edge weights to save: it is rebuilt from the
    raster (a prefix sum) in every process.
    """
    key = cache.graph_key(inputs, speed)
    graph = _GRAPHS.get(key)
    if graph is not None:
        return graph, False
    if spec.planner != "stencil":
        graph = planning.build_planner(spec, speed)
        _GRAPHS.clear()
        _GRAPHS[key] = graph
        return graph, False  # a prefix sum, not path planning: a cache hit stays a hit
    (data,) = store.get_many([key])
    built = data is None
    if data is None:
        graph = planning.build_graph(spec, speed)
        store.set_many({key: cache.encode_graph(graph)})
    else:
        graph = cache.decode_graph(data, spec, speed)
    _GRAPHS.clear()  # keep one: graphs can be large and a worker serves one scenario at a time
    _GRAPHS[key] = graph
    return graph, built


_GRAPHS: dict[str, planning.Planner] = {}


def compute_and_store(graph: planning.Planner, points: np.ndarray, keys: Sequence[str],
                      store: cache.Store) -> planning.TargetFields:
    """Plan the time-to-go fields of ``points``, offer each to the store under its key, and
    return them (the store is a cache: it may evict or refuse, the caller keeps these)."""
    fields = planning.target_fields(graph, points)
    store.set_many(
        {
            key: cache.encode_arrays({"times": fields.times[i], "next_hop": fields.next_hop[i]})
            for i, key in enumerate(keys)
        }
    )
    return fields


def target_fields(
    scenario: Scenario,
    spec: planning.PlanningSpec,
    speed: float,
    ctx: Context,
    stats: PlanStats,
    progress: Callable[[float], None],
    points: np.ndarray | None = None,
) -> tuple[planning.Planner, planning.TargetFields]:
    """Every target's field for one speed (or those of ``points``, e.g. recovery points):
    from the cache where present, planned otherwise."""
    inputs = planning_inputs(scenario)
    gkey = cache.graph_key(inputs, speed)
    points = convert.target_points(scenario) if points is None else points
    keys = [cache.field_key(gkey, p) for p in points]
    rows: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for key, value in zip(keys, ctx.store.get_many(keys), strict=True):
        if value is not None:
            a = cache.decode_arrays(value)
            rows[key] = (a["times"], a["next_hop"])
    missing = [i for i, key in enumerate(keys) if key not in rows]
    graph, built = build_graph_cached(inputs, spec, speed, ctx.store)
    stats.graphs_built += int(built)
    stats.fields_reused += len(points) - len(missing)

    done = [0]  # fields of this speed planned so far, for the progress bar

    def local(pts: np.ndarray, ks: Sequence[str]) -> None:
        fields = compute_and_store(graph, pts, ks, ctx.store)
        for i, key in enumerate(ks):
            rows[key] = (fields.times[i], fields.next_hop[i])
        stats.fields_computed += len(ks)
        done[0] += len(ks)
        progress(min(1.0, done[0] / max(1, len(missing))))

    if missing and ctx.fanout is not None:
        ctx.fanout.compute(inputs, speed, points[missing], [keys[i] for i in missing], local)
        remote = [i for i in missing if keys[i] not in rows]
        for i, value in zip(remote, ctx.store.get_many([keys[i] for i in remote]), strict=True):
            if value is None:  # evicted or lost since another worker stored it
                local(points[[i]], [keys[i]])
            else:
                a = cache.decode_arrays(value)
                rows[keys[i]] = (a["times"], a["next_hop"])
                stats.fields_computed += 1
    elif missing:
        chunk = max(1, math.ceil(len(missing) / 10))  # ten progress steps
        for start in range(0, len(missing), chunk):
            part = missing[start : start + chunk]
            local(points[part], [keys[i] for i in part])
    fields = planning.TargetFields(
        times=np.stack([rows[k][0] for k in keys]),
        next_hop=np.stack([rows[k][1] for k in keys]),
        points=points,
    )
    return graph, fields


def plan(scenario: Scenario, ctx: Context, stats: PlanStats) -> tuple[np.ndarray, list[Any]]:
    """The (P, n+m, n) cost tensor and, per speed profile, (graph, fields) for route geometry."""
    started = time.perf_counter()
    speeds, profiles = convert.speed_profiles(scenario)
    if scenario.cost_matrix is not None:
        return convert.given_times(scenario), []
    geo.check_positions(scenario, ctx.datasets)
    spec = convert.planning_spec(scenario, ctx.datasets)
    grid = planning.rasterise(spec)  # once, for both checks
    planning.check_positions(spec, convert.target_points(scenario),
                             [t.id for t in scenario.targets], "targets", grid=grid)
    planning.check_positions(spec, convert.vehicle_points(scenario),
                             [v.id for v in scenario.vehicles], "vehicles", grid=grid)
    sources = np.vstack([convert.target_points(scenario), convert.vehicle_points(scenario)])
    layers, planned = [], []
    for p, speed in enumerate(speeds):
        def part(fraction: float, p: int = p) -> None:
            ctx.report(COST_MATRIX_SHARE * (p + fraction) / len(speeds))

        graph, fields = target_fields(scenario, spec, speed, ctx, stats, part)
        layers.append(planning.times_from(graph, fields, sources))
        planned.append((graph, fields))
    stats.seconds = time.perf_counter() - started
    return np.stack(layers), planned


@dataclass
class EndLegs:
    """Times from every target to each vehicle's recovery point, ``(m, n)`` (0 for an open
    route), and per speed profile the (graph, fields) of the recovery points, for geometry."""

    times: np.ndarray
    index: np.ndarray  # (m,) vehicle k's recovery point in its profile's fields, -1: none
    planned: dict[int, tuple[planning.Planner, planning.TargetFields]]


def plan_ends(scenario: Scenario, ctx: Context, stats: PlanStats) -> EndLegs:
    """The legs into the recovery points: one time-to-go field per distinct point and speed
    (cached like the targets' fields), or the ``<vehicle id>:end`` columns of a given matrix.

    Raises
    ------
    PlanningError
        A recovery point in an obstacle, path ``("vehicles", k, "end")``.
    """
    n, m = len(scenario.targets), len(scenario.vehicles)
    points, index = convert.end_points(scenario)
    if scenario.cost_matrix is not None:
        return EndLegs(convert.given_end_times(scenario), index, {})
    times = np.zeros((m, n))
    planned: dict[int, tuple[planning.Planner, planning.TargetFields]] = {}
    if not len(points):
        return EndLegs(times, index, planned)
    started = time.perf_counter()
    spec = convert.planning_spec(scenario, ctx.datasets)
    owners = [int(np.flatnonzero(index == e)[0]) for e in range(len(points))]
    try:
        planning.check_positions(spec, points, [scenario.vehicles[k].id for k in owners],
                                 "vehicles")
    except PlanningError as exc:
        e = int(exc.path[1]) if len(exc.path) > 1 else 0
        raise PlanningError(exc.message.replace("vehicle", "end point of vehicle", 1),
                            ("vehicles", owners[e], "end")) from None
    speeds, profiles = convert.speed_profiles(scenario)
    local = np.full(m, -1, dtype=np.int64)
    for p in sorted({int(profiles[k]) for k in range(m) if index[k] >= 0}):
        mine = np.flatnonzero((profiles == p) & (index >= 0))
        used, local[mine] = np.unique(index[mine], return_inverse=True)  # this speed's points
        graph, fields = target_fields(scenario, spec, speeds[p], ctx, stats,
                                      lambda f: ctx.report(COST_MATRIX_SHARE), points[used])
        into = planning.times_from(graph, fields, convert.target_points(scenario))  # (n, E_p)
        times[mine] = into[:, local[mine]].T
        planned[p] = (graph, fields)
    stats.seconds += time.perf_counter() - started  # part of the cost matrix's time
    return EndLegs(times, local, planned)


def problem_of(scenario: Scenario, times: np.ndarray, end_times: np.ndarray | None = None,
               objective: Objective = "total_time") -> assignment.Problem:
    """The pure assignment problem of ``scenario`` with its travel times (and the legs to
    the recovery points, when any)."""
    _, profiles = convert.speed_profiles(scenario)
    return assignment.Problem(
        times=times,
        target_ids=tuple(t.id for t in scenario.targets),
        vehicle_ids=tuple(v.id for v in scenario.vehicles),
        demands=tuple(tuple(t.demands) for t in scenario.targets),
        capabilities=tuple(v.capability for v in scenario.vehicles),
        profiles=profiles,
        vehicle_positions=convert.vehicle_points(scenario),
        communication_range=scenario.communication_range,
        service=convert.service_times(scenario),
        endurance=convert.endurances(scenario),
        end_times=np.zeros((len(profiles), len(scenario.targets))) if end_times is None
        else end_times,
        objective=objective,
    )


def route_legs(scenario: Scenario, solution: assignment.Solution, times: np.ndarray,
               planned: list[Any], ends: EndLegs | None = None) -> list[list[planning.Route]]:
    """Each vehicle's legs as planned polylines (straight segments for a given cost matrix),
    the final leg to its recovery point included when it has one and a route."""
    _, profiles = convert.speed_profiles(scenario)
    targets = convert.target_points(scenario)
    vehicles = convert.vehicle_points(scenario)
    n = len(targets)
    out: list[list[planning.Route]] = []
    for k, route in enumerate(solution.routes):
        legs = []
        here_point, here_node = vehicles[k], n + k
        for j in route:
            if planned:
                graph, fields = planned[profiles[k]]
                legs.append(planning.route(graph, fields, j, here_point))
            else:
                time_ = times[profiles[k], here_node, j]
                legs.append(planning.straight_route(here_point, targets[j], time_))
            here_point, here_node = targets[j], j
        if ends is not None and route and ends.index[k] >= 0:
            home = scenario.vehicles[k].end
            assert home is not None
            if ends.planned:
                graph, fields = ends.planned[int(profiles[k])]
                legs.append(planning.route(graph, fields, int(ends.index[k]), here_point))
            else:
                legs.append(planning.straight_route(here_point, np.asarray(home, dtype=float),
                                                    ends.times[k, route[-1]]))
        out.append(legs)
    return out


def explain_unreachable(scenario: Scenario, exc: UnreachableError,
                        datasets: DatasetStore | None = None) -> UnreachableError:
    """Say why a planned target is unreachable: walled off by obstacles from every vehicle of
    the capability, or (in the same open water) against a current faster than the vehicle."""
    path = exc.path
    if scenario.cost_matrix is not None or len(path) < 4 or path[0] != "targets":
        return exc
    j = int(path[1])
    capability = scenario.targets[j].demands[int(path[3])]
    capable = [k for k, v in enumerate(scenario.vehicles) if v.capability == capability]
    starts = convert.vehicle_points(scenario)[capable]  # planning metres, whatever the frame
    grid = planning.rasterise(convert.planning_spec(scenario, datasets))
    if not planning.same_water(grid, convert.target_points(scenario)[j], starts):
        why = "obstacles wall it off from every such vehicle"
    elif scenario.grid.planner == "stencil":
        why = (f"open water connects them, but against the current none of the stencil's "
               f"{scenario.grid.stencil} move directions makes way there (the default "
               f"'anyangle' planner steers any course)")
    else:
        why = ("the current is faster than the vehicle on every way there: open water "
               "connects them, but no course through it can make way against the current")
    return UnreachableError(f"{exc.message}: {why}", path)


def solve_request(request: JobRequest, ctx: Context | None = None) -> dict[str, Any]:
    """Run a whole job and return the contract's FeatureCollection (summary included)."""
    ctx = ctx or Context()
    scenario = request.scenario
    stats = PlanStats()
    times, planned = plan(scenario, ctx, stats)
    ends = plan_ends(scenario, ctx, stats)
    problem = problem_of(scenario, times, ends.times, request.objective)

    def assignment_progress(fraction: float) -> None:
        ctx.report(COST_MATRIX_SHARE + (1 - COST_MATRIX_SHARE) * fraction)

    try:
        solution = assignment.solve(problem, request.algorithm, seed=request.seed,
                                    options=dict(request.options), progress=assignment_progress)
    except UnreachableError as exc:
        raise explain_unreachable(scenario, exc, ctx.datasets) from None
    legs = route_legs(scenario, solution, times, planned, ends)
    summary = {
        "algorithm": solution.algorithm,
        "seed": solution.seed,
        "objective": solution.objective,
        "objective_kind": solution.objective_kind,
        "total_time": solution.total_time,
        "makespan": solution.makespan,
        "lower_bound": solution.lower_bound,
        "q": finite_or_none(solution.q),
        "paper_lower_bound": solution.paper_lower_bound,
        "paper_q": finite_or_none(solution.paper_q),
        "routes": solution.routes_by_id(problem),
        "runtime_s": {
            "cost_matrix": stats.seconds,
            "assignment": solution.runtime_s,
            "cache_hit": bool(planned) and stats.fields_computed == stats.graphs_built == 0,
            "fields_computed": stats.fields_computed,
            "fields_reused": stats.fields_reused,
        },
        "iterations": solution.iterations,
        "rounds": solution.rounds,
        "messages": solution.messages,
        "units": UNITS if scenario.frame is None else GEO_UNITS,
        "crs": "local" if scenario.frame is None else "EPSG:4326",
    }
    ctx.progress(1.0)
    dump = scenario.model_dump(mode="json")
    collection = feature_collection(dump["vehicles"], dump["targets"], legs, solution.routes,
                                    summary)
    if scenario.frame is not None:
        geo.to_wgs84(collection, scenario.frame, scenario.crs == "EPSG:4326")
    return collection
