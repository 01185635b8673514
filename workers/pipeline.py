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
from driftfleet.workers import assignment, convert, geo, planning
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.datasets import DatasetStore
from driftfleet.workers.errors import (
    DeadlineExceededError,
    PlanningError,
    UnreachableError,
    timeout_message,
)
from driftfleet.workers.geojson import feature_collection
from driftfleet.workers.runtime import cache

COST_MATRIX_SHARE = 0.5
"""Part of the progress bar given to path planning (the rest goes to the assignment)."""


FIELDS_IN_MEMORY_BYTES = 256 * 1024 * 1024
"""Default of `Context.fields_in_memory_bytes`: the largest total size of a job's time-to-go
fields (12 bytes per cell, target and speed) that it keeps in memory and in the cache. Above
it the job streams: each chunk of fields becomes matrix columns and is dropped, and after the
assignment only the fields of the legs used are planned again, so memory no longer grows with
cells x targets x speeds."""


Item = dict[str, Any]
"""One target of a batch, JSON-able: ``{"point": [x, y], "key": field key}``, plus
``"starts": [[x, y], ...]`` when the legs from those starts are wanted instead of columns."""


class Fanout(Protocol):
    """Runs batches of items, possibly on other workers, which leave their outputs (matrix
    columns, fields, legs: see `plan_items`) in the store; ``local`` runs a batch here and
    ``outputs`` names the store keys a finished batch has left."""

    def compute(
        self,
        planning_inputs: dict[str, Any],
        speed: float,
        items: list[Item],
        task: dict[str, Any],
        local: Callable[[list[Item]], None],
        outputs: Callable[[list[Item]], list[str]],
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
    fields_in_memory_bytes: int | None = None  # None: FIELDS_IN_MEMORY_BYTES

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
    fields_replanned: int = 0
    graphs_built: int = 0
    cache_bytes: int = 0
    seconds: float = 0.0


def planning_inputs(scenario: Scenario) -> dict[str, Any]:
    """Exactly what determines the planner's graph, as canonical wire dicts (the cache key).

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
        store.set_many({key: cache.encode_arrays(planning.graph_arrays(graph))})
    else:
        graph = planning.graph_from_arrays(cache.decode_arrays(data), spec, speed)
    _GRAPHS.clear()  # keep one: graphs can be large and a worker serves one scenario at a time
    _GRAPHS[key] = graph
    return graph, built


_GRAPHS: dict[str, planning.Planner] = {}


def plan_targets(graph: planning.Planner, points: np.ndarray, keys: Sequence[str],
                 sources: np.ndarray, keep_fields: bool,
                 store: cache.Store) -> tuple[planning.TargetFields, np.ndarray, int]:
    """Plan the fields of ``points`` and their matrix columns from ``sources``; offer the
    columns (and the fields when ``keep_fields``) to the store. Returns the fields, the
    ``(len(sources), k)`` columns and the bytes offered (the store may evict or refuse)."""
    fields = planning.target_fields(graph, points)
    columns = planning.times_from(graph, fields, sources)
    digest = cache.sources_digest(sources)
    items = {cache.column_key(key, digest): cache.encode_arrays({"times": columns[:, i]})
             for i, key in enumerate(keys)}
    if keep_fields:
        items.update({
            key: cache.encode_arrays({"times": fields.times[i], "next_hop": fields.next_hop[i]})
            for i, key in enumerate(keys)
        })
    store.set_many(items)
    return fields, columns, sum(len(v) for v in items.values())


def plan_items(graph: planning.Planner, gkey: str, items: list[Item], task: dict[str, Any],
               store: cache.Store) -> tuple[planning.TargetFields, np.ndarray | None,
                                            dict[str, planning.Route], int]:
    """Plan the fields of a batch's targets and leave in the store what ``task`` asks for:
    with ``task["sources"]`` the matrix columns from those points (and the fields when
    ``task["keep_fields"]``), otherwise every item's legs from its ``"starts"``. Returns the
    fields, the columns (or None), the legs by key and the bytes offered to the store."""
    points = np.asarray([item["point"] for item in items], dtype=float).reshape(-1, 2)
    keys = [item["key"] for item in items]
    if task.get("sources") is not None:
        sources = np.asarray(task["sources"], dtype=float).reshape(-1, 2)
        fields, columns, size = plan_targets(graph, points, keys, sources,
                                             bool(task["keep_fields"]), store)
        return fields, columns, {}, size
    fields = planning.target_fields(graph, points)
    legs = {
        cache.leg_key(gkey, start, points[i]): planning.route(graph, fields, i, np.asarray(start))
        for i, item in enumerate(items)
        for start in item["starts"]
    }
    encoded = {key: cache.encode_route(leg) for key, leg in legs.items()}
    store.set_many(encoded)
    return fields, None, legs, sum(len(v) for v in encoded.values())


@dataclass
class SpeedPlan:
    """One speed profile's planning: its keys, the graph (loaded on first need) and, for
    jobs under FIELDS_IN_MEMORY_BYTES, the fields, kept for the route geometry."""

    scenario: Scenario
    spec: planning.PlanningSpec
    speed: float
    store: cache.Store
    stats: PlanStats
    keep_fields: bool
    inputs: dict[str, Any] = field(init=False)
    gkey: str = field(init=False)
    points: np.ndarray = field(init=False)
    keys: list[str] = field(init=False)
    fields: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    _checked: bool = False

    def __post_init__(self) -> None:
        self.inputs = planning_inputs(self.scenario)
        self.gkey = cache.graph_key(self.inputs, self.speed)
        self.points = convert.target_points(self.scenario)
        self.keys = [cache.field_key(self.gkey, p) for p in self.points]

    def graph(self) -> planning.Planner:
        """The graph, from the process's one-graph cache: not held here, so a job with several
        speeds never keeps more than one graph of a million cells alive."""
        graph = _GRAPHS.get(self.gkey)
        if graph is None:
            graph, built = build_graph_cached(self.inputs, self.spec, self.speed, self.store)
            self.stats.graphs_built += int(built)
        if not self._checked:  # positions, once, before the first field is planned
            check_positions(self.scenario, self.spec, graph.grid)
            self._checked = True
        return graph

    def field_of(self, js: Sequence[int]) -> planning.TargetFields:
        """The fields of targets ``js``: kept, cached or planned again."""
        missing = [j for j in js if j not in self.fields]
        if missing and self.keep_fields:
            self._take_cached(missing)
            missing = [j for j in js if j not in self.fields]
        got = dict(self.fields)
        for start in range(0, len(missing), REPLAN_CHUNK):
            part = missing[start : start + REPLAN_CHUNK]
            planned = planning.target_fields(self.graph(), self.points[part])
            self.stats.fields_replanned += len(part)
            for i, j in enumerate(part):
                got[j] = (planned.times[i], planned.next_hop[i])
        return planning.TargetFields(
            times=np.stack([got[j][0] for j in js]),
            next_hop=np.stack([got[j][1] for j in js]),
            points=self.points[list(js)],
        )

    def _take_cached(self, js: Sequence[int]) -> None:
        for j, value in zip(js, self.store.get_many([self.keys[j] for j in js]), strict=True):
            if value is not None:
                a = cache.decode_arrays(value)
                self.fields[j] = (a["times"], a["next_hop"])
                self.stats.cache_bytes += len(value)


REPLAN_CHUNK = 8
"""Fields planned at once when a streaming job plans its legs' fields again (memory bound)."""


def check_positions(scenario: Scenario, spec: planning.PlanningSpec,
                    grid: planning.CellGrid) -> None:
    planning.check_positions(spec, convert.target_points(scenario),
                             [t.id for t in scenario.targets], "targets", grid=grid)
    planning.check_positions(spec, convert.vehicle_points(scenario),
                             [v.id for v in scenario.vehicles], "vehicles", grid=grid)


def speed_layer(plan_: SpeedPlan, sources: np.ndarray, ctx: Context,
                progress: Callable[[float], None]) -> np.ndarray:
    """The ``(n + m, n)`` matrix layer of one speed: cached columns where present, columns
    from cached fields next (small jobs), planned fields for the rest."""
    stats, store = plan_.stats, plan_.store
    n = len(plan_.keys)
    digest = cache.sources_digest(sources)
    col_keys = [cache.column_key(k, digest) for k in plan_.keys]
    layer = np.full((sources.shape[0], n), np.nan)  # every entry is filled below
    have = np.zeros(n, dtype=bool)

    def take_columns(js: Sequence[int]) -> None:
        for j, value in zip(js, store.get_many([col_keys[j] for j in js]), strict=True):
            if value is not None:
                layer[:, j] = cache.decode_arrays(value)["times"]
                have[j] = True
                stats.cache_bytes += len(value)

    take_columns(range(n))
    stats.fields_reused += int(have.sum())
    if plan_.keep_fields and not have.all():
        # Vehicles moved: their columns changed, the targets' fields did not.
        cached = [int(j) for j in np.flatnonzero(~have)]
        plan_._take_cached(cached)
        reuse = [j for j in cached if j in plan_.fields]
        if reuse:
            fields = plan_.field_of(reuse)
            layer[:, reuse] = planning.times_from(plan_.graph(), fields, sources)
            have[reuse] = True
            stats.fields_reused += len(reuse)
    # Targets at one position share their field: plan it once, copy its column at the end.
    index: dict[str, int] = {}
    unplanned = [int(j) for j in np.flatnonzero(~have)]
    for j in unplanned:
        index.setdefault(plan_.keys[j], j)
    twins = [j for j in unplanned if index[plan_.keys[j]] != j]
    missing = list(index.values())
    done = [0]  # fields of this speed planned so far, for the progress bar
    task = {"sources": sources.tolist(), "keep_fields": plan_.keep_fields}

    def local(items: list[Item]) -> None:
        fields, columns, _, size = plan_items(plan_.graph(), plan_.gkey, items, task, store)
        assert columns is not None
        for i, item in enumerate(items):
            j = index[item["key"]]
            layer[:, j] = columns[:, i]
            have[j] = True
            if plan_.keep_fields:
                plan_.fields[j] = (fields.times[i], fields.next_hop[i])
        stats.fields_computed += len(items)
        stats.cache_bytes += size
        done[0] += len(items)
        progress(min(1.0, done[0] / max(1, len(missing))))

    def item(j: int) -> Item:
        return {"point": plan_.points[j].tolist(), "key": plan_.keys[j]}

    if missing and ctx.fanout is not None:
        ctx.fanout.compute(plan_.inputs, plan_.speed, [item(j) for j in missing], task, local,
                           lambda items: [cache.column_key(i["key"], digest) for i in items])
        remote = [j for j in missing if not have[j]]
        take_columns(remote)
        stats.fields_computed += int(have[remote].sum())
        for j in remote:
            if not have[j]:  # evicted or lost since another worker stored it
                local([item(j)])
    elif missing:
        chunk = max(1, math.ceil(len(missing) / 10))  # ten progress steps
        if not plan_.keep_fields:
            chunk = min(chunk, REPLAN_CHUNK)  # streaming: memory grows with the chunk
        for start in range(0, len(missing), chunk):
            local([item(j) for j in missing[start : start + chunk]])
    for j in twins:
        first = index[plan_.keys[j]]
        layer[:, j] = layer[:, first]
        if first in plan_.fields:
            plan_.fields[j] = plan_.fields[first]
    assert not np.isnan(layer).any(), "a matrix column was never filled"
    return layer


def plan(scenario: Scenario, ctx: Context, stats: PlanStats) -> tuple[np.ndarray, list[Any]]:
    """The (P, n+m, n) cost tensor and, per speed profile, its `SpeedPlan` for the geometry."""
    started = time.perf_counter()
    speeds, profiles = convert.speed_profiles(scenario)
    if scenario.cost_matrix is not None:
        return convert.given_times(scenario), []
    geo.check_positions(scenario, ctx.datasets)
    spec = convert.planning_spec(scenario, ctx.datasets)
    ny, nx = spec.shape
    cells = ny * nx
    budget = ctx.fields_in_memory_bytes
    budget = FIELDS_IN_MEMORY_BYTES if budget is None else budget
    keep = cells * len(scenario.targets) * len(speeds) * 12 <= budget
    sources = np.vstack([convert.target_points(scenario), convert.vehicle_points(scenario)])
    layers, planned = [], []
    for p, speed in enumerate(speeds):
        def part(fraction: float, p: int = p) -> None:
            ctx.report(COST_MATRIX_SHARE * (p + fraction) / len(speeds))

        plan_ = SpeedPlan(scenario, spec, speed, ctx.store, stats, keep)
        layers.append(speed_layer(plan_, sources, ctx, part))
        planned.append(plan_)
    stats.seconds = time.perf_counter() - started
    return np.stack(layers), planned


@dataclass
class EndLegs:
    """Times from every target to each vehicle's recovery point, ``(m, n)`` (0 for an open
    route), and per speed profile the recovery points and their field keys, for geometry."""

    times: np.ndarray
    index: np.ndarray  # (m,) vehicle k's recovery point among its profile's points, -1: none
    points: dict[int, tuple[np.ndarray, list[str]]]


def plan_ends(scenario: Scenario, ctx: Context, stats: PlanStats,
              planned: list[SpeedPlan]) -> EndLegs:
    """The legs into the recovery points: per distinct point and speed one time-to-go field,
    whose column from the targets is cached like theirs (and the field with it, for the final
    leg's geometry), or the ``<vehicle id>:end`` columns of a given matrix.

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
    by_profile: dict[int, tuple[np.ndarray, list[str]]] = {}
    if not len(points):
        return EndLegs(times, index, by_profile)
    started = time.perf_counter()
    spec = planned[0].spec
    owners = [int(np.flatnonzero(index == e)[0]) for e in range(len(points))]
    try:
        planning.check_positions(spec, points, [scenario.vehicles[k].id for k in owners],
                                 "vehicles")
    except PlanningError as exc:
        e = int(exc.path[1]) if len(exc.path) > 1 else 0
        raise PlanningError(exc.message.replace("vehicle", "end point of vehicle", 1),
                            ("vehicles", owners[e], "end")) from None
    _, profiles = convert.speed_profiles(scenario)
    targets = convert.target_points(scenario)
    digest = cache.sources_digest(targets)
    local = np.full(m, -1, dtype=np.int64)
    for p in sorted({int(profiles[k]) for k in range(m) if index[k] >= 0}):
        plan_ = planned[p]
        mine = np.flatnonzero((profiles == p) & (index >= 0))
        used, local[mine] = np.unique(index[mine], return_inverse=True)  # this speed's points
        keys = [cache.field_key(plan_.gkey, q) for q in points[used]]
        cached = ctx.store.get_many([cache.column_key(k, digest) for k in keys])
        if all(v is not None for v in cached):
            into = np.stack([cache.decode_arrays(v)["times"] for v in cached if v], axis=1)
            stats.fields_reused += len(keys)
            stats.cache_bytes += sum(len(v) for v in cached if v)
        else:
            _, into, size = plan_targets(plan_.graph(), points[used], keys, targets, True,
                                         ctx.store)
            stats.fields_computed += len(keys)
            stats.cache_bytes += size
        times[mine] = into[:, local[mine]].T  # into: (n, E_p)
        by_profile[p] = (points[used], keys)
    stats.seconds += time.perf_counter() - started  # part of the cost matrix's time
    return EndLegs(times, local, by_profile)


def end_leg(plan_: SpeedPlan, ends: EndLegs, p: int, e: int,
            start: np.ndarray) -> planning.Route:
    """The final leg from ``start`` into recovery point ``e`` of profile ``p``: on its field
    from the store, or planned again."""
    points, keys = ends.points[p]
    (value,) = plan_.store.get_many([keys[e]])
    if value is not None:
        a = cache.decode_arrays(value)
        fields = planning.TargetFields(times=a["times"][None], next_hop=a["next_hop"][None],
                                       points=points[[e]])
    else:
        fields = planning.target_fields(plan_.graph(), points[[e]])
        plan_.stats.fields_replanned += 1
    return planning.route(plan_.graph(), fields, 0, start)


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
               planned: list[Any], stats: PlanStats, ctx: Context | None = None,
               ends: EndLegs | None = None) -> list[list[planning.Route]]:
    """Each vehicle's legs as planned polylines (straight segments for a given cost matrix),
    the final leg to its recovery point included when it has one and a route.

    Cached legs are taken as they are; the others are walked on their target's field, which
    a streaming job plans again here, once per (speed, target) among the legs it still needs.
    """
    legs = _target_legs(scenario, solution, times, planned, stats, ctx)
    if ends is None:
        return legs
    _, profiles = convert.speed_profiles(scenario)
    targets = convert.target_points(scenario)
    for k, route in enumerate(solution.routes):
        if not route or ends.index[k] < 0:
            continue
        here = targets[route[-1]]
        if planned:
            p = int(profiles[k])
            legs[k].append(end_leg(planned[p], ends, p, int(ends.index[k]), here))
        else:
            home = scenario.vehicles[k].end
            assert home is not None
            legs[k].append(planning.straight_route(here, np.asarray(home, dtype=float),
                                                   ends.times[k, route[-1]]))
    return legs


def _target_legs(scenario: Scenario, solution: assignment.Solution, times: np.ndarray,
                 planned: list[Any], stats: PlanStats,
                 ctx: Context | None) -> list[list[planning.Route]]:
    """The legs into the targets of every route (see `route_legs`)."""
    _, profiles = convert.speed_profiles(scenario)
    targets = convert.target_points(scenario)
    vehicles = convert.vehicle_points(scenario)
    n = len(targets)
    wanted: list[list[tuple[int, np.ndarray, int]]] = []  # per vehicle: (profile, start, j)
    for k, route in enumerate(solution.routes):
        here = [vehicles[k]] + [targets[j] for j in route]
        wanted.append([(int(profiles[k]), here[i], j) for i, j in enumerate(route)])
    if not planned:
        return [
            [planning.straight_route(start, targets[j],
                                     times[p, n + k if i == 0 else solution.routes[k][i - 1], j])
             for i, (p, start, j) in enumerate(legs)]
            for k, legs in enumerate(wanted)
        ]
    flat = [leg for legs in wanted for leg in legs]
    keys = [cache.leg_key(planned[p].gkey, start, targets[j]) for p, start, j in flat]
    got: dict[str, planning.Route] = {}
    store = planned[0].store
    unique = list(dict.fromkeys(keys))
    for key, value in zip(unique, store.get_many(unique), strict=True):
        if value is not None:
            got[key] = cache.decode_route(value)
            stats.cache_bytes += len(value)
    todo: dict[tuple[int, int], list[tuple[str, np.ndarray]]] = {}
    for key, (p, start, j) in zip(keys, flat, strict=True):
        if key not in got:
            todo.setdefault((p, j), []).append((key, start))
    fresh: dict[str, bytes] = {}
    # Last speed first: its graph is the one the process still holds.
    for p, plan_ in reversed(list(enumerate(planned))):
        js = sorted(j for q, j in todo if q == p)
        if js and ctx is not None and ctx.fanout is not None and not plan_.keep_fields:
            # A streaming job plans these fields again: share that over the workers too.
            _fan_out_legs(plan_, js, todo, p, got, ctx.fanout)
            continue
        for start_ in range(0, len(js), REPLAN_CHUNK):
            part = js[start_ : start_ + REPLAN_CHUNK]
            fields = plan_.field_of(part)
            graph = plan_.graph()
            for i, j in enumerate(part):
                for key, start in todo[(p, j)]:
                    got[key] = planning.route(graph, fields, i, start)
                    fresh[key] = cache.encode_route(got[key])
    store.set_many(fresh)
    stats.cache_bytes += sum(len(v) for v in fresh.values())
    out, it = [], iter(keys)
    for legs in wanted:
        out.append([got[next(it)] for _ in legs])
    return out


def _fan_out_legs(plan_: SpeedPlan, js: list[int],
                  todo: dict[tuple[int, int], list[tuple[str, np.ndarray]]], p: int,
                  got: dict[str, planning.Route], fanout: Fanout) -> None:
    """Plan the legs of targets ``js`` (speed ``p``) through the fan-out, into ``got``."""
    stats, store = plan_.stats, plan_.store
    task: dict[str, Any] = {"sources": None, "keep_fields": False}

    def local(items: list[Item]) -> None:
        _, _, legs, size = plan_items(plan_.graph(), plan_.gkey, items, task, store)
        got.update(legs)
        stats.fields_replanned += len(items)
        stats.cache_bytes += size

    items = [{"point": plan_.points[j].tolist(), "key": plan_.keys[j],
              "starts": [start.tolist() for _, start in todo[(p, j)]]} for j in js]
    target = {plan_.keys[j]: j for j in js}
    fanout.compute(plan_.inputs, plan_.speed, items, task, local,
                   lambda batch: [key for i in batch for key, _ in todo[(p, target[i["key"]])]])
    for j, item in zip(js, items, strict=True):
        wanted = [key for key, _ in todo[(p, j)] if key not in got]
        found = {k: v for k, v in zip(wanted, store.get_many(wanted), strict=True) if v}
        if len(found) == len(wanted):
            got.update({key: cache.decode_route(value) for key, value in found.items()})
            stats.fields_replanned += int(bool(wanted))
            stats.cache_bytes += sum(len(value) for value in found.values())
        else:  # evicted or lost since another worker stored it
            local([item])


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
    ends = plan_ends(scenario, ctx, stats, planned)
    problem = problem_of(scenario, times, ends.times, request.objective)

    def assignment_progress(fraction: float) -> None:
        ctx.report(COST_MATRIX_SHARE + (1 - COST_MATRIX_SHARE) * fraction)

    try:
        solution = assignment.solve(problem, request.algorithm, seed=request.seed,
                                    options=dict(request.options), progress=assignment_progress)
    except UnreachableError as exc:
        raise explain_unreachable(scenario, exc, ctx.datasets) from None
    legs = route_legs(scenario, solution, times, planned, stats, ctx, ends)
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
            "cache_hit": bool(planned) and stats.graphs_built == 0
            and stats.fields_computed == stats.fields_replanned == 0,
            "fields_computed": stats.fields_computed,
            "fields_reused": stats.fields_reused,
            "fields_replanned": stats.fields_replanned,
            "cache_bytes": stats.cache_bytes,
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
