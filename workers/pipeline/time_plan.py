"""A mission in a current that changes in time: its travel-time functions, sampled at a few
departure times over the mission's horizon, and its routes replayed at their real departures.

Why sampled functions: a leg's time depends on when it sets off, so the frozen planner's
matrix becomes one matrix per departure time. One forward search in time per source and
departure (`planning.time_search`) gives a source's legs to every target and recovery point;
the assignment interpolates between the samples (`assignment.leg_functions`). Where the
samples sit matters more than how many there are: the horizon is the latest finish of a
quick plan on the matrix at the mission start (greedy, stretched by ``HORIZON_MARGIN``),
cut at the field's last time, after which the current no longer changes and every leg
keeps its last sample. Each line is cached by content like the frozen matrix lines.

Every leg the plan uses is then searched again at its real departure (`replay`): that
gives the route drawn, its ETAs and headings, and the exact leg time the result reports.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from driftfleet.workers import assignment, planning
from driftfleet.workers.errors import (
    AssignmentError,
    InfeasibleError,
    PlanningError,
    UnreachableError,
)
from driftfleet.workers.mission import Mission
from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import Item
from driftfleet.workers.pipeline.context import COST_MATRIX_SHARE, Context, PlanStats
from driftfleet.workers.planning.time_search import kernel_args, lines_in_time, route_in_time

DEPARTURES = 6
"""Departure times sampled over the horizon (besides the vehicles' release times)."""
HORIZON_MARGIN = 1.25
"""The horizon is this much longer than the quick plan's latest finish."""


@dataclass
class TimePlan:
    """The sampled travel-time functions of a mission and the planners behind them.

    ``times[j, p, i, k]``: the leg from node ``i`` (target ``i``, or vehicle ``i - n``'s
    start) to target ``k`` with profile ``p`` departing at ``departures[j]``; ``end_times[j,
    v, k]``: from target ``k`` to vehicle ``v``'s recovery point (0 for an open route)."""

    departures: np.ndarray
    times: np.ndarray
    end_times: np.ndarray
    planners: list[planning.Planner]
    horizon: float
    lines_computed: int = 0
    lines_reused: int = 0
    cache_bytes: int = 0
    seconds: float = 0.0
    args: list[tuple] = field(default_factory=list, repr=False)


def _destinations(mission: Mission) -> np.ndarray:
    """Targets then recovery points: the points every line is measured at."""
    return np.vstack([mission.targets, mission.ends.reshape(-1, 2)])


def _lines(
    mission: Mission,
    plan: TimePlan,
    departs: np.ndarray,
    ctx: Context,
    progress: tuple[float, float],
) -> np.ndarray:
    """``(J, P, n + m, n + E)``: every source's line at every departure of ``departs`` (a
    vehicle's only with its own profile; ``inf`` elsewhere), cached lines taken."""
    n, m = mission.n, mission.m
    dest = _destinations(mission)
    out = np.full((len(departs), len(plan.planners), n + m, len(dest)), np.inf)
    for p in range(len(plan.planners)):
        rows = list(range(n)) + [n + k for k in range(m) if mission.profiles[k] == p]
        lo, hi = progress
        share = (
            lo + (hi - lo) * p / len(plan.planners),
            lo + (hi - lo) * (p + 1) / len(plan.planners),
        )
        _ProfileLines(mission, plan, p, dest, out[:, p], ctx, share).run(departs, rows)
    return out


class _ProfileLines:
    """One speed profile's lines in time: cached ones taken, the rest planned in batches of
    (source, departure) items, fanned out when the context can (`batches._timed_items` runs
    them on the other workers), lost batches planned here."""

    def __init__(
        self,
        mission: Mission,
        plan: TimePlan,
        p: int,
        dest: np.ndarray,
        out: np.ndarray,
        ctx: Context,
        progress: tuple[float, float],
    ) -> None:
        assert mission.planning_inputs is not None
        self.mission, self.plan, self.p, self.dest, self.out = mission, plan, p, dest, out
        self.ctx, self.progress = ctx, progress
        self.gkey = cache.graph_key(mission.planning_inputs, plan.planners[p].speed)
        self.digest = cache.sources_digest(dest)
        self.sources = np.vstack([mission.targets, mission.vehicles])
        self.where: dict[str, tuple[int, int]] = {}
        self.done = 0
        self.total = 1

    def run(self, departs: np.ndarray, rows: list[int]) -> None:
        pairs = [(j, i) for j in range(len(departs)) for i in rows]
        keys = [
            cache.timed_line_key(self.gkey, self.sources[i], float(departs[j]), self.digest)
            for j, i in pairs
        ]
        items: list[Item] = []
        for (j, i), key, value in zip(pairs, keys, self.ctx.store.get_many(keys), strict=True):
            if value is not None:
                self.out[j, i] = cache.decode_arrays(value)["times"]
                self.plan.lines_reused += 1
                self.plan.cache_bytes += len(value)
                continue
            self.where[key] = (j, i)
            items.append(
                {
                    "point": self.sources[i].tolist(),
                    "key": key,
                    "direction": "time",
                    "depart": float(departs[j]),
                }
            )
        self.total = max(1, len(items))
        if items and self.ctx.fanout is not None:
            assert self.mission.planning_inputs is not None
            self.ctx.fanout.compute(
                self.mission.planning_inputs,
                self.plan.planners[self.p].speed,
                items,
                {"timed_points": self.dest.tolist()},
                self.local,
                lambda batch: [b["key"] for b in batch],
            )
            self._take_remote(items)
        else:
            chunk = max(1, math.ceil(len(items) / 10))  # ten progress steps
            for start in range(0, len(items), chunk):
                self.local(items[start : start + chunk])

    def local(self, batch: list[Item]) -> None:
        got = lines_in_time(
            self.plan.planners[self.p],
            np.asarray([b["point"] for b in batch], dtype=float),
            np.asarray([b["depart"] for b in batch], dtype=float),
            self.dest,
            args=self.plan.args[self.p],
        )
        stored = {}
        for r, b in enumerate(batch):
            j, i = self.where.pop(b["key"])
            self.out[j, i] = got[r]
            stored[b["key"]] = cache.encode_arrays({"times": got[r]})
        self.ctx.store.set_many(stored)
        self.plan.lines_computed += len(batch)
        self.plan.cache_bytes += sum(len(v) for v in stored.values())
        self.done += len(batch)
        lo, hi = self.progress
        self.ctx.report(lo + (hi - lo) * min(1.0, self.done / self.total))

    def _take_remote(self, items: list[Item]) -> None:
        """What other workers planned is in the store; what they lost is planned here."""
        left = [b for b in items if b["key"] in self.where]
        lost = []
        for b, value in zip(left, self.ctx.store.get_many([b["key"] for b in left]), strict=True):
            if value is None:
                lost.append(b)
                continue
            j, i = self.where.pop(b["key"])
            self.out[j, i] = cache.decode_arrays(value)["times"]
            self.plan.lines_computed += 1
            self.plan.cache_bytes += len(value)
        if lost:
            self.local(lost)


def _split(mission: Mission, lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lines as the matrix ``(J, P, n + m, n)`` and the end legs ``(J, m, n)``."""
    n, m = mission.n, mission.m
    times = np.ascontiguousarray(lines[..., :n])
    ends = np.zeros((lines.shape[0], m, n))
    for k in range(m):
        e = int(mission.end_index[k])
        if e >= 0:
            ends[:, k, :] = lines[:, int(mission.profiles[k]), :n, n + e]
    return times, ends


def _horizon(mission: Mission, times: np.ndarray, ends: np.ndarray, objective: str) -> float:
    """The latest finish of a quick plan (greedy) on the functions at the mission start,
    stretched by HORIZON_MARGIN; where greedy finds nothing, the work shared out evenly, or
    no end (the whole time the current changes) when some target is closed at the start."""
    from driftfleet.workers.pipeline.problem import problem_of

    try:
        problem = problem_of(mission, times[0], ends[0], objective)  # type: ignore[arg-type]
        solution = assignment.solve(problem, "greedy")
        finish = float(solution.makespan)
    except (AssignmentError, InfeasibleError, PlanningError, UnreachableError):
        into = np.where(np.isfinite(times[0]), times[0], np.nan)
        n = into.shape[-1]
        into[:, np.arange(n), np.arange(n)] = np.nan  # a target's leg to itself is no way in
        if np.isnan(into).all(axis=(0, 1)).any():
            # A target no leg reaches at the start (a current faster than the vehicles)
            # may open up later, the vehicle holding station until then: sample the whole
            # time the current changes.
            return math.inf
        legs = np.nanmin(into, axis=(0, 1))
        work = float(legs.sum() + mission.service.sum())
        finish = float(mission.release.max(initial=0.0)) + work / max(1, mission.m)
    return HORIZON_MARGIN * max(finish, 1.0)


def plan_in_time(
    mission: Mission,
    ctx: Context,
    stats: PlanStats,
    objective: str = "total_time",
    samples: int = DEPARTURES,
) -> TimePlan:
    """The mission's travel-time functions (module docstring)."""
    started = time.perf_counter()
    spec = mission.spec
    assert spec is not None and isinstance(spec.field, planning.TimeVaryingField)
    planners = [planning.build_planner(spec, speed) for speed in mission.speeds]
    from driftfleet.workers.pipeline.matrix import check_positions

    check_positions(mission, spec, planners[0].grid)
    _check_ends(mission, spec)
    plan = TimePlan(np.zeros(0), np.zeros(0), np.zeros(0), planners, 0.0)
    plan.args = [kernel_args(p) for p in planners]
    releases = np.unique(np.concatenate([[0.0], mission.release]))
    first = _lines(mission, plan, releases[:1], ctx, (0.0, 0.2 * COST_MATRIX_SHARE))
    times0, ends0 = _split(mission, first)
    # The current stops changing at its last time; one before the mission start (a field
    # whose times all come before it) is held for the whole mission: departures from 0 on.
    last_field = max(0.0, float(spec.field.times[-1]))
    plan.horizon = _horizon(mission, times0, ends0, objective)
    grid = np.linspace(0.0, min(plan.horizon, last_field), max(2, samples))
    departs = np.unique(np.concatenate([grid, np.minimum(releases, last_field)]))
    rest = _lines(mission, plan, departs[1:], ctx, (0.2 * COST_MATRIX_SHARE, COST_MATRIX_SHARE))
    plan.departures = departs
    plan.times, plan.end_times = _split(mission, np.concatenate([first, rest]))
    plan.seconds = time.perf_counter() - started
    stats.seconds = plan.seconds
    stats.fields_computed += plan.lines_computed
    stats.fields_reused += plan.lines_reused
    stats.cache_bytes += plan.cache_bytes
    return plan


def _check_ends(mission: Mission, spec: planning.PlanningSpec) -> None:
    if not len(mission.ends):
        return
    owners = [int(np.flatnonzero(mission.end_index == e)[0]) for e in range(len(mission.ends))]
    try:
        planning.check_positions(
            spec, mission.ends, [mission.vehicle_ids[k] for k in owners], "vehicles"
        )
    except PlanningError as exc:
        e = int(exc.path[1]) if len(exc.path) > 1 else 0
        raise PlanningError(
            exc.message.replace("vehicle", "end point of vehicle", 1),
            ("vehicles", owners[e], "end"),
        ) from None


@dataclass
class Replay:
    """The plan executed in the moving field: each vehicle's legs as drawn, and per leg when
    it was ready, when it set off (after holding station) and when it arrived, keyed as
    `assignment.ReplayedLegs` wants them."""

    legs: list[list[planning.Route]]
    exact: assignment.leg_functions.Replayed
    exact_ends: assignment.leg_functions.Replayed


def _timed(
    planner: planning.Planner, start: np.ndarray, ready: float, set_off: float, end: np.ndarray
) -> tuple[planning.Route, float]:
    """The leg searched at ``ready`` and, when the functions say holding station pays, at
    ``set_off``: the earlier arrival, with the hold drawn as a stationary first waypoint.
    Returns the route (its ``eta`` from ``ready``) and its set-off time. A leg the current
    closes at ``ready`` (the functions hold station for a later sample) is the held one."""
    try:
        leg: planning.Route | None = route_in_time(planner, start, ready, end)
    except PlanningError:
        if set_off <= ready:
            raise
        leg = None
    if set_off > ready:
        later = route_in_time(planner, start, set_off, end)
        if leg is None or set_off + later.travel_time < ready + leg.travel_time:
            return held(later, set_off - ready), set_off
    assert leg is not None
    return leg, ready


def held(leg: planning.Route, hold: float) -> planning.Route:
    """``leg`` after holding station ``hold`` seconds at its start."""
    return planning.Route(
        np.vstack([leg.points[:1], leg.points]),
        np.concatenate([[0.0], leg.eta + hold]),
        np.concatenate([[np.nan], leg.heading]),
        leg.travel_time + hold,
    )


def replay(
    mission: Mission,
    plan: TimePlan,
    problem: assignment.Problem,
    routes: Sequence[Sequence[int]],
) -> Replay:
    """Search every leg of ``routes`` again at its real departure: the vehicle sets off at its
    release, holds station where the functions say waiting pays, waits at a target until its
    window opens, serves, and leaves (`assignment.schedule`)."""
    functions = problem.in_time
    assert functions is not None
    n = mission.n
    out = Replay([], {}, {})
    for k, route in enumerate(routes):
        p = int(mission.profiles[k])
        planner = plan.planners[p]
        t = float(mission.release[k])
        here, node = mission.vehicles[k], n + k
        legs: list[planning.Route] = []
        for j in route:
            off = functions.set_off(p, node, int(j), t)
            leg, off = _timed(planner, here, t, off, mission.targets[j])
            legs.append(leg)
            out.exact[(p, node, int(j))] = (t, off, t + leg.travel_time)
            begin = max(t + leg.travel_time, float(mission.earliest[j]))
            t = begin + float(mission.service[j])
            here, node = mission.targets[j], int(j)
        e = int(mission.end_index[k])
        if route and e >= 0:
            off = functions.end_set_off(k, int(route[-1]), t)
            leg, off = _timed(planner, here, t, off, mission.ends[e])
            legs.append(leg)
            out.exact_ends[(k, int(route[-1]))] = (t, off, t + leg.travel_time)
        out.legs.append(legs)
    return out
