"""The cost matrix of a mission: per speed profile, the targets' columns (and, any-angle, the
vehicles' rows), from cached lines, kept or cached fields, or planned (fanned out when the
context can); the fields kept for the route geometry while the job is small enough."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from driftfleet.workers import planning
from driftfleet.workers.mission import Mission
from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import Direction, Item, lines_of, plan_fields, plan_items
from driftfleet.workers.pipeline.context import COST_MATRIX_SHARE, Context, PlanStats
from driftfleet.workers.pipeline.graphs import build_graph_cached, held_graph

FIELDS_IN_MEMORY_BYTES = 256 * 1024 * 1024
"""Default of `Context.fields_in_memory_bytes`: the largest total size of a job's fields (12
bytes per cell, for every target and speed, plus every vehicle's forward field) that it keeps
in memory and in the cache. Above it the job streams: each chunk of fields becomes matrix
lines and is dropped, and after the assignment only the fields of the legs used are planned
again, so memory no longer grows with cells x targets x speeds."""


@dataclass
class SpeedPlan:
    """One speed profile's planning: its keys, the graph (loaded on first need) and, for
    jobs under FIELDS_IN_MEMORY_BYTES, the fields, kept for the route geometry.

    With the any-angle planner (``forward``) the matrix columns are measured from the targets
    only and the profile's vehicles get rows from their forward fields; the stencil planner
    measures every column from the targets and all vehicles (the paper's method)."""

    mission: Mission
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
        assert self.mission.planning_inputs is not None
        self.inputs = self.mission.planning_inputs
        self.gkey = cache.graph_key(self.inputs, self.speed)
        self.forward = self.spec.planner != "stencil"
        self.points = self.mission.targets
        self.keys = [cache.field_key(self.gkey, p) for p in self.points]
        starts = self.mission.vehicles
        profiles = self.mission.profiles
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
        graph = held_graph(self.gkey)
        if graph is None:
            graph, built = build_graph_cached(self.inputs, self.spec, self.speed, self.store)
            self.stats.graphs_built += int(built)
        if not self._checked:  # positions, once, before the first field is planned
            check_positions(self.mission, self.spec, graph.grid)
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


def check_positions(mission: Mission, spec: planning.PlanningSpec, grid: planning.CellGrid) -> None:
    """Name any target or vehicle in a blocked cell (path ``(kind, index, "position")``)."""
    planning.check_positions(spec, mission.targets, list(mission.target_ids), "targets", grid=grid)
    planning.check_positions(
        spec, mission.vehicles, list(mission.vehicle_ids), "vehicles", grid=grid
    )


def speed_layer(plan_: SpeedPlan, ctx: Context, progress: Callable[[float], None]) -> np.ndarray:
    """The ``(n + m, n)`` matrix layer of one speed: the targets' columns and (any-angle) the
    rows of this speed's vehicles, planned in one round (fanned out when the context can); a
    vehicle of another speed never travels on this layer, so its row is ``inf``."""
    n, m = len(plan_.keys), plan_.mission.m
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


def plan(mission: Mission, ctx: Context, stats: PlanStats) -> tuple[np.ndarray, list[SpeedPlan]]:
    """The (P, n+m, n) cost tensor and, per speed profile, its `SpeedPlan` for the geometry."""
    started = time.perf_counter()
    speeds = mission.speeds
    if mission.given_times is not None:
        return mission.given_times, []
    spec = mission.spec
    assert spec is not None, "a mission without given times has a planning spec"
    ny, nx = spec.shape
    cells = ny * nx
    budget = ctx.fields_in_memory_bytes
    budget = FIELDS_IN_MEMORY_BYTES if budget is None else budget
    forward = mission.m if spec.planner != "stencil" else 0
    keep = cells * (mission.n * len(speeds) + forward) * 12 <= budget
    layers, planned = [], []
    for p, speed in enumerate(speeds):

        def part(fraction: float, p: int = p) -> None:
            ctx.report(COST_MATRIX_SHARE * (p + fraction) / len(speeds))

        plan_ = SpeedPlan(mission, spec, speed, ctx.store, stats, keep, p)
        layers.append(speed_layer(plan_, ctx, part))
        planned.append(plan_)
    stats.seconds = time.perf_counter() - started
    return np.stack(layers), planned
