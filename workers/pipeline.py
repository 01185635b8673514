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
from driftfleet.schemas.result import UNITS
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import assignment, cache, convert, planning
from driftfleet.workers.errors import MissionError
from driftfleet.workers.geojson import feature_collection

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
    report once passed: the embedded executor's threads cannot be killed, so jobs check."""

    store: cache.Store = field(default_factory=cache.MemoryStore)
    progress: Callable[[float], None] = lambda fraction: None
    fanout: Fanout | None = None
    deadline: float | None = None
    timeout_s: float | None = None
    fields_in_memory_bytes: int | None = None  # None: FIELDS_IN_MEMORY_BYTES

    def report(self, fraction: float) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            limit = f" of {self.timeout_s:g} s" if self.timeout_s is not None else ""
            raise DeadlineExceededError(f"job exceeded its timeout{limit}")
        self.progress(fraction)


class DeadlineExceededError(MissionError):
    code = "timeout"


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
    """Exactly what determines the stencil graph, as canonical wire dicts (the cache key)."""
    return scenario.model_dump(mode="json", include={"region", "grid", "field", "obstacles"})


def build_graph_cached(inputs: dict[str, Any], spec: planning.PlanningSpec, speed: float,
                       store: cache.Store) -> tuple[planning.StencilGraph, bool]:
    """The stencil graph for (spec, speed) and whether it had to be built.

    Looked up in this process first, then in the store (so other workers and later jobs load
    it instead of rebuilding the edge weights), and built and stored only when both miss.
    """
    key = cache.graph_key(inputs, speed)
    graph = _GRAPHS.get(key)
    if graph is not None:
        return graph, False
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


_GRAPHS: dict[str, planning.StencilGraph] = {}


def plan_targets(graph: planning.StencilGraph, points: np.ndarray, keys: Sequence[str],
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


def plan_items(graph: planning.StencilGraph, gkey: str, items: list[Item], task: dict[str, Any],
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

    def graph(self) -> planning.StencilGraph:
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
    layer = np.empty((sources.shape[0], n))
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
    missing = [int(j) for j in np.flatnonzero(~have)]
    index = {plan_.keys[j]: j for j in missing}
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
    return layer


def plan(scenario: Scenario, ctx: Context, stats: PlanStats) -> tuple[np.ndarray, list[Any]]:
    """The (P, n+m, n) cost tensor and, per speed profile, its `SpeedPlan` for the geometry."""
    started = time.perf_counter()
    speeds, profiles = convert.speed_profiles(scenario)
    if scenario.cost_matrix is not None:
        return convert.given_times(scenario), []
    spec = convert.planning_spec(scenario)
    r = scenario.region
    cells = math.ceil((r.x_max - r.x_min) / spec.cell_size) * math.ceil(
        (r.y_max - r.y_min) / spec.cell_size)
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


def problem_of(scenario: Scenario, times: np.ndarray) -> assignment.Problem:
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
    )


def route_legs(scenario: Scenario, solution: assignment.Solution, times: np.ndarray,
               planned: list[Any], stats: PlanStats,
               ctx: Context | None = None) -> list[list[planning.Route]]:
    """Each vehicle's legs as planned polylines (straight segments for a given cost matrix).

    Cached legs are taken as they are; the others are walked on their target's field, which
    a streaming job plans again here, once per (speed, target) among the legs it still needs.
    """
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


def solve_request(request: JobRequest, ctx: Context | None = None) -> dict[str, Any]:
    """Run a whole job and return the contract's FeatureCollection (summary included)."""
    ctx = ctx or Context()
    scenario = request.scenario
    stats = PlanStats()
    times, planned = plan(scenario, ctx, stats)
    problem = problem_of(scenario, times)

    def assignment_progress(fraction: float) -> None:
        ctx.report(COST_MATRIX_SHARE + (1 - COST_MATRIX_SHARE) * fraction)

    solution = assignment.solve(problem, request.algorithm, seed=request.seed,
                                options=dict(request.options), progress=assignment_progress)
    legs = route_legs(scenario, solution, times, planned, stats, ctx)
    summary = {
        "algorithm": solution.algorithm,
        "seed": solution.seed,
        "objective": solution.objective,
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
        "units": UNITS,
    }
    ctx.progress(1.0)
    dump = scenario.model_dump(mode="json")
    return feature_collection(dump["vehicles"], dump["targets"], legs, solution.routes, summary)
