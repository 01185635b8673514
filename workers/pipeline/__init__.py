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
from driftfleet.workers import assignment, planning
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.errors import (
    DeadlineExceededError,
    PlanningError,
    UnreachableError,
    timeout_message,
)
from driftfleet.workers.geo import frames
from driftfleet.workers.geo.datasets import DatasetStore
from driftfleet.workers.outputs import scenario_layers
from driftfleet.workers.outputs.geojson import feature_collection
from driftfleet.workers.pipeline import convert
from driftfleet.workers.pipeline.batches import (
    Direction,
    Item,
    lines_of,
    plan_fields,
    plan_items,
    plan_lines,
)
from driftfleet.workers.runtime import cache

COST_MATRIX_SHARE = 0.5
"""Part of the progress bar given to path planning (the rest goes to the assignment)."""


FIELDS_IN_MEMORY_BYTES = 256 * 1024 * 1024
"""Default of `Context.fields_in_memory_bytes`: the largest total size of a job's fields (12
bytes per cell, for every target and speed, plus every vehicle's forward field) that it keeps
in memory and in the cache. Above it the job streams: each chunk of fields becomes matrix
lines and is dropped, and after the assignment only the fields of the legs used are planned
again, so memory no longer grows with cells x targets x speeds."""


class Fanout(Protocol):
    """Runs batches of items, possibly on other workers, which leave their outputs (matrix
    lines, fields, legs: see `batches.plan_items`) in the store; ``local`` runs a batch here and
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


def build_graph_cached(
    inputs: dict[str, Any], spec: planning.PlanningSpec, speed: float, store: cache.Store
) -> tuple[planning.Planner, bool]:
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


def has_graph(key: str) -> bool:
    """Whether this process holds the graph with cache key ``key`` (its one-graph cache)."""
    return key in _GRAPHS


@dataclass
class SpeedPlan:
    """One speed profile's planning: its keys, the graph (loaded on first need) and, for
    jobs under FIELDS_IN_MEMORY_BYTES, the fields, kept for the route geometry.

    With the any-angle planner (``forward``) the matrix columns are measured from the targets
    only and the profile's vehicles get rows from their forward fields; the stencil planner
    measures every column from the targets and all vehicles (the paper's method)."""

    scenario: Scenario
    spec: planning.PlanningSpec
    speed: float
    store: cache.Store
    stats: PlanStats
    keep_fields: bool
    profile: int = 0
    inputs: dict[str, Any] = field(init=False)
    gkey: str = field(init=False)
    forward: bool = field(init=False)
    points: np.ndarray = field(init=False)
    keys: list[str] = field(init=False)
    sources: np.ndarray = field(init=False)
    vehicles: np.ndarray = field(init=False)  # this profile's vehicles (forward only)
    origins: np.ndarray = field(init=False)
    okeys: list[str] = field(init=False)
    kept: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = field(init=False)
    _checked: bool = False

    def __post_init__(self) -> None:
        self.inputs = planning_inputs(self.scenario)
        self.gkey = cache.graph_key(self.inputs, self.speed)
        self.forward = self.spec.planner != "stencil"
        self.points = convert.target_points(self.scenario)
        self.keys = [cache.field_key(self.gkey, p) for p in self.points]
        starts = convert.vehicle_points(self.scenario)
        _, profiles = convert.speed_profiles(self.scenario)
        if self.forward:
            self.sources = self.points
            self.vehicles = np.flatnonzero(profiles == self.profile)
        else:
            self.sources = np.vstack([self.points, starts])
            self.vehicles = np.zeros(0, dtype=np.int64)
        self.origins = starts[self.vehicles].reshape(-1, 2)
        self.okeys = [cache.origin_key(self.gkey, p) for p in self.origins]
        self.kept = {"to": {}, "from": {}}

    def of(self, direction: Direction) -> tuple[np.ndarray, list[str], np.ndarray]:
        """The points, field keys and the points their lines are measured at."""
        if direction == "to":
            return self.points, self.keys, self.sources
        return self.origins, self.okeys, self.points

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

    def field_of(self, js: Sequence[int], direction: Direction = "to") -> planning.TargetFields:
        """The fields ``js`` (targets, or this profile's vehicles for ``"from"``): kept,
        cached or planned again."""
        kept = self.kept[direction]
        points = self.of(direction)[0]
        missing = [j for j in js if j not in kept]
        if missing and self.keep_fields:
            self._take_cached(missing, direction)
            missing = [j for j in js if j not in kept]
        got = dict(kept)
        for start in range(0, len(missing), REPLAN_CHUNK):
            part = missing[start : start + REPLAN_CHUNK]
            planned = plan_fields(self.graph(), points[part], direction)
            self.stats.fields_replanned += len(part)
            for i, j in enumerate(part):
                got[j] = (planned.times[i], planned.next_hop[i])
        return planning.TargetFields(
            times=np.stack([got[j][0] for j in js]),
            next_hop=np.stack([got[j][1] for j in js]),
            points=points[list(js)],
        )

    def _take_cached(self, js: Sequence[int], direction: Direction = "to") -> None:
        keys = self.of(direction)[1]
        for j, value in zip(js, self.store.get_many([keys[j] for j in js]), strict=True):
            if value is not None:
                a = cache.decode_arrays(value)
                self.kept[direction][j] = (a["times"], a["next_hop"])
                self.stats.cache_bytes += len(value)


REPLAN_CHUNK = 8
"""Fields planned at once when a streaming job plans its legs' fields again (memory bound)."""


def check_positions(
    scenario: Scenario, spec: planning.PlanningSpec, grid: planning.CellGrid
) -> None:
    planning.check_positions(
        spec,
        convert.target_points(scenario),
        [t.id for t in scenario.targets],
        "targets",
        grid=grid,
    )
    planning.check_positions(
        spec,
        convert.vehicle_points(scenario),
        [v.id for v in scenario.vehicles],
        "vehicles",
        grid=grid,
    )


def speed_layer(plan_: SpeedPlan, ctx: Context, progress: Callable[[float], None]) -> np.ndarray:
    """The ``(n + m, n)`` matrix layer of one speed: the targets' columns and (any-angle) the
    rows of this speed's vehicles, planned in one round (fanned out when the context can); a
    vehicle of another speed never travels on this layer, so its row is ``inf``."""
    n, m = len(plan_.keys), len(plan_.scenario.vehicles)
    parts = [_Lines(plan_, "to")]
    if plan_.forward and len(plan_.okeys):
        parts.append(_Lines(plan_, "from"))
    _plan_lines(plan_, parts, ctx, progress)
    if not plan_.forward:
        return parts[0].lines.T
    layer = np.full((n + m, n), np.inf)
    layer[:n] = parts[0].lines.T
    if len(parts) > 1:
        layer[n + plan_.vehicles] = parts[1].lines
    return layer


class _Lines:
    """One direction's ``(k, d)`` matrix lines of one speed (see `lines_of`) while they are
    planned: cached lines taken, lines from kept or cached fields next (small jobs); the rest
    is ``missing``, one field per distinct point (fields at one point are one field)."""

    def __init__(self, plan_: SpeedPlan, direction: Direction) -> None:
        self.plan, self.direction = plan_, direction
        self.points, self.keys, others = plan_.of(direction)
        self.kept = plan_.kept[direction]
        k = len(self.keys)
        self.digest = cache.sources_digest(others)
        self.line_keys = [cache.column_key(key, self.digest) for key in self.keys]
        self.lines = np.full((k, others.shape[0]), np.nan)  # every entry is filled
        self.have = np.zeros(k, dtype=bool)
        self.take(range(k))
        plan_.stats.fields_reused += int(self.have.sum())
        if plan_.keep_fields and not self.have.all():
            # The points the lines are measured at moved; the fields did not.
            cached = [int(j) for j in np.flatnonzero(~self.have)]
            plan_._take_cached(cached, direction)
            reuse = [j for j in cached if j in self.kept]
            if reuse:
                fields = plan_.field_of(reuse, direction)
                self.lines[reuse] = lines_of(plan_.graph(), fields, others, direction)
                self.have[reuse] = True
                plan_.stats.fields_reused += len(reuse)
        self.index: dict[str, int] = {}
        unplanned = [int(j) for j in np.flatnonzero(~self.have)]
        for j in unplanned:
            self.index.setdefault(self.keys[j], j)
        self.twins = [j for j in unplanned if self.index[self.keys[j]] != j]
        self.missing = list(self.index.values())

    def take(self, js: Sequence[int]) -> None:
        values = self.plan.store.get_many([self.line_keys[j] for j in js])
        for j, value in zip(js, values, strict=True):
            if value is not None:
                self.lines[j] = cache.decode_arrays(value)["times"]
                self.have[j] = True
                self.plan.stats.cache_bytes += len(value)

    def item(self, j: int) -> Item:
        return {"point": self.points[j].tolist(), "key": self.keys[j], "direction": self.direction}

    def output(self, item: Item) -> str:
        return cache.column_key(item["key"], self.digest)

    def absorb(self, item: Item, fields: planning.TargetFields, i: int, line: np.ndarray) -> None:
        j = self.index[item["key"]]
        self.lines[j] = line
        self.have[j] = True
        if self.plan.keep_fields:
            self.kept[j] = (fields.times[i], fields.next_hop[i])

    def finish(self, local: Callable[[list[Item]], None]) -> None:
        """Take what other workers planned, plan here what they lost, copy the twins."""
        remote = [j for j in self.missing if not self.have[j]]
        if remote:
            self.take(remote)
            self.plan.stats.fields_computed += int(self.have[remote].sum())
            for j in remote:
                if not self.have[j]:  # evicted or lost since another worker stored it
                    local([self.item(j)])
        for j in self.twins:
            first = self.index[self.keys[j]]
            self.lines[j] = self.lines[first]
            if first in self.kept:
                self.kept[j] = self.kept[first]
        assert not np.isnan(self.lines).any(), "a matrix line was never filled"


def _plan_lines(
    plan_: SpeedPlan, parts: list[_Lines], ctx: Context, progress: Callable[[float], None]
) -> None:
    """Plan the missing fields of ``parts`` (both directions in one round, so the workers
    share one batch list) into their lines."""
    stats, store = plan_.stats, plan_.store
    by = {part.direction: part for part in parts}
    items = [part.item(j) for part in parts for j in part.missing]
    task: dict[str, Any] = {"keep_fields": plan_.keep_fields, "sources": plan_.sources.tolist()}
    if "from" in by:
        task["targets"] = plan_.points.tolist()
    done = [0]  # fields planned so far, for the progress bar

    def local(batch: list[Item]) -> None:
        fields, lines, _, size = plan_items(plan_.graph(), plan_.gkey, batch, task, store)
        assert lines is not None
        for i, item in enumerate(batch):
            by[item["direction"]].absorb(item, fields, i, lines[i])
        stats.fields_computed += len(batch)
        stats.cache_bytes += size
        done[0] += len(batch)
        progress(min(1.0, done[0] / max(1, len(items))))

    if items and ctx.fanout is not None:
        ctx.fanout.compute(
            plan_.inputs,
            plan_.speed,
            items,
            task,
            local,
            lambda batch: [by[i["direction"]].output(i) for i in batch],
        )
    elif items:
        chunk = max(1, math.ceil(len(items) / 10))  # ten progress steps
        if not plan_.keep_fields:
            chunk = min(chunk, REPLAN_CHUNK)  # streaming: memory grows with the chunk
        for start in range(0, len(items), chunk):
            local(items[start : start + chunk])
    for part in parts:
        part.finish(local)


def plan(scenario: Scenario, ctx: Context, stats: PlanStats) -> tuple[np.ndarray, list[Any]]:
    """The (P, n+m, n) cost tensor and, per speed profile, its `SpeedPlan` for the geometry."""
    started = time.perf_counter()
    speeds, _profiles = convert.speed_profiles(scenario)
    if scenario.cost_matrix is not None:
        return convert.given_times(scenario), []
    frames.check_positions(scenario, ctx.datasets)
    spec = convert.planning_spec(scenario, ctx.datasets)
    ny, nx = spec.shape
    cells = ny * nx
    budget = ctx.fields_in_memory_bytes
    budget = FIELDS_IN_MEMORY_BYTES if budget is None else budget
    forward = len(scenario.vehicles) if spec.planner != "stencil" else 0
    keep = cells * (len(scenario.targets) * len(speeds) + forward) * 12 <= budget
    layers, planned = [], []
    for p, speed in enumerate(speeds):

        def part(fraction: float, p: int = p) -> None:
            ctx.report(COST_MATRIX_SHARE * (p + fraction) / len(speeds))

        plan_ = SpeedPlan(scenario, spec, speed, ctx.store, stats, keep, p)
        layers.append(speed_layer(plan_, ctx, part))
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


def plan_ends(
    scenario: Scenario, ctx: Context, stats: PlanStats, planned: list[SpeedPlan]
) -> EndLegs:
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
        planning.check_positions(
            spec, points, [scenario.vehicles[k].id for k in owners], "vehicles"
        )
    except PlanningError as exc:
        e = int(exc.path[1]) if len(exc.path) > 1 else 0
        raise PlanningError(
            exc.message.replace("vehicle", "end point of vehicle", 1),
            ("vehicles", owners[e], "end"),
        ) from None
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
            _, lines, size = plan_lines(plan_.graph(), points[used], keys, targets, True, ctx.store)
            into = lines.T
            stats.fields_computed += len(keys)
            stats.cache_bytes += size
        times[mine] = into[:, local[mine]].T  # into: (n, E_p)
        by_profile[p] = (points[used], keys)
    stats.seconds += time.perf_counter() - started  # part of the cost matrix's time
    return EndLegs(times, local, by_profile)


def end_leg(plan_: SpeedPlan, ends: EndLegs, p: int, e: int, start: np.ndarray) -> planning.Route:
    """The final leg from ``start`` into recovery point ``e`` of profile ``p``: on its field
    from the store, or planned again."""
    points, keys = ends.points[p]
    (value,) = plan_.store.get_many([keys[e]])
    if value is not None:
        a = cache.decode_arrays(value)
        fields = planning.TargetFields(
            times=a["times"][None], next_hop=a["next_hop"][None], points=points[[e]]
        )
    else:
        fields = planning.target_fields(plan_.graph(), points[[e]])
        plan_.stats.fields_replanned += 1
    return planning.route(plan_.graph(), fields, 0, start)


def problem_of(
    scenario: Scenario,
    times: np.ndarray,
    end_times: np.ndarray | None = None,
    objective: Objective = "total_time",
) -> assignment.Problem:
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
        end_times=np.zeros((len(profiles), len(scenario.targets)))
        if end_times is None
        else end_times,
        objective=objective,
    )


def route_legs(
    scenario: Scenario,
    solution: assignment.Solution,
    times: np.ndarray,
    planned: list[Any],
    stats: PlanStats,
    ctx: Context | None = None,
    ends: EndLegs | None = None,
) -> list[list[planning.Route]]:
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
            legs[k].append(
                planning.straight_route(
                    here, np.asarray(home, dtype=float), ends.times[k, route[-1]]
                )
            )
    return legs


def _target_legs(
    scenario: Scenario,
    solution: assignment.Solution,
    times: np.ndarray,
    planned: list[Any],
    stats: PlanStats,
    ctx: Context | None,
) -> list[list[planning.Route]]:
    """The legs into the targets of every route (see `route_legs`): a route's first leg on
    its vehicle's forward field (any-angle), the others on their target's field."""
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
            [
                planning.straight_route(
                    start, targets[j], times[p, n + k if i == 0 else solution.routes[k][i - 1], j]
                )
                for i, (p, start, j) in enumerate(legs)
            ]
            for k, legs in enumerate(wanted)
        ]
    # (profile, direction, field index, start, j): "from" legs leave vehicle k's start, field
    # index = k's place among its profile's vehicles.
    flat: list[tuple[int, Direction, int, np.ndarray, int]] = []
    for k, legs in enumerate(wanted):
        for i, (p, start, j) in enumerate(legs):
            if i == 0 and planned[p].forward:
                flat.append((p, "from", int(np.searchsorted(planned[p].vehicles, k)), start, j))
            else:
                flat.append((p, "to", j, start, j))
    keys = [
        cache.out_leg_key(planned[p].gkey, start, targets[j])
        if d == "from"
        else cache.leg_key(planned[p].gkey, start, targets[j])
        for p, d, _, start, j in flat
    ]
    got: dict[str, planning.Route] = {}
    store = planned[0].store
    unique = list(dict.fromkeys(keys))
    for key, value in zip(unique, store.get_many(unique), strict=True):
        if value is not None:
            got[key] = cache.decode_route(value)
            stats.cache_bytes += len(value)
    # (profile, direction, field index) -> [(key, the leg's other end: start or target)]
    todo: dict[tuple[int, Direction, int], list[tuple[str, np.ndarray]]] = {}
    for key, (p, d, f, start, j) in zip(keys, flat, strict=True):
        if key not in got:
            todo.setdefault((p, d, f), []).append((key, start if d == "to" else targets[j]))
    fresh: dict[str, bytes] = {}
    # Last speed first: its graph is the one the process still holds.
    for p, plan_ in reversed(list(enumerate(planned))):
        directions: tuple[Direction, ...] = ("to", "from")
        wanted_fields = {d: sorted(f for q, e, f in todo if q == p and e == d) for d in directions}
        if not any(wanted_fields.values()):
            continue
        if ctx is not None and ctx.fanout is not None and not plan_.keep_fields:
            # A streaming job plans these fields again: share that over the workers too,
            # both directions in one round.
            _fan_out_legs(plan_, wanted_fields, todo, got, ctx.fanout)
            continue
        for d, fs in wanted_fields.items():
            for start_ in range(0, len(fs), REPLAN_CHUNK):
                part = fs[start_ : start_ + REPLAN_CHUNK]
                fields = plan_.field_of(part, d)
                graph = plan_.graph()
                for i, f in enumerate(part):
                    for key, other in todo[(p, d, f)]:
                        if d == "to":
                            got[key] = planning.route(graph, fields, i, other)
                        else:
                            assert isinstance(graph, planning.AnyAngleGrid)
                            got[key] = planning.route_from(graph, fields, i, other)
                        fresh[key] = cache.encode_route(got[key])
    store.set_many(fresh)
    stats.cache_bytes += sum(len(v) for v in fresh.values())
    out, it = [], iter(keys)
    for legs in wanted:
        out.append([got[next(it)] for _ in legs])
    return out


def _fan_out_legs(
    plan_: SpeedPlan,
    wanted: dict[Direction, list[int]],
    todo: dict[tuple[int, Direction, int], list[tuple[str, np.ndarray]]],
    got: dict[str, planning.Route],
    fanout: Fanout,
) -> None:
    """Plan the legs on the fields ``wanted`` (per direction, speed ``plan_.profile``)
    through the fan-out, in one round, into ``got``."""
    stats, store, p = plan_.stats, plan_.store, plan_.profile
    task: dict[str, Any] = {"keep_fields": False}

    def local(items: list[Item]) -> None:
        _, _, legs, size = plan_items(plan_.graph(), plan_.gkey, items, task, store)
        got.update(legs)
        stats.fields_replanned += len(items)
        stats.cache_bytes += size

    items: list[Item] = []
    for d, fs in wanted.items():
        points, keys, _ = plan_.of(d)
        ends = "starts" if d == "to" else "ends"
        for f in fs:
            # "legs": the item's output keys (twins at one point share a field key, not legs)
            items.append(
                {
                    "point": points[f].tolist(),
                    "key": keys[f],
                    "direction": d,
                    ends: [other.tolist() for _, other in todo[(p, d, f)]],
                    "legs": [key for key, _ in todo[(p, d, f)]],
                }
            )

    fanout.compute(
        plan_.inputs,
        plan_.speed,
        items,
        task,
        local,
        lambda batch: [key for i in batch for key in i["legs"]],
    )
    for item in items:
        missing = [key for key in item["legs"] if key not in got]
        found = {k: v for k, v in zip(missing, store.get_many(missing), strict=True) if v}
        if len(found) == len(missing):
            got.update({key: cache.decode_route(value) for key, value in found.items()})
            stats.fields_replanned += int(bool(missing))
            stats.cache_bytes += sum(len(value) for value in found.values())
        else:  # evicted or lost since another worker stored it
            local([item])


def explain_unreachable(
    scenario: Scenario, exc: UnreachableError, datasets: DatasetStore | None = None
) -> UnreachableError:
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
        why = (
            f"open water connects them, but against the current none of the stencil's "
            f"{scenario.grid.stencil} move directions makes way there (the default "
            f"'anyangle' planner steers any course)"
        )
    else:
        why = (
            "the current is faster than the vehicle on every way there: open water "
            "connects them, but no course through it can make way against the current"
        )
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
        solution = assignment.solve(
            problem,
            request.algorithm,
            seed=request.seed,
            options=dict(request.options),
            progress=assignment_progress,
        )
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
            "cache_hit": bool(planned)
            and stats.graphs_built == 0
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
    collection = feature_collection(
        dump["vehicles"], dump["targets"], legs, solution.routes, summary
    )
    if scenario.frame is not None:
        frames.to_wgs84(collection, scenario.frame, scenario.crs == "EPSG:4326")
    return scenario_layers.complete(collection, scenario, ctx.datasets)
