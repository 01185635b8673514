"""A solved mission as the contract's result: the summary and the route FeatureCollection."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from driftfleet.schemas.result import GEO_UNITS, UNITS
from driftfleet.schemas.scenario import instant_after, start_time_text
from driftfleet.workers import assignment, planning
from driftfleet.workers.assignment.solution import route_schedule
from driftfleet.workers.geo import frames
from driftfleet.workers.mission import Mission
from driftfleet.workers.outputs.geojson import feature_collection
from driftfleet.workers.outputs.schedule import apply_schedule
from driftfleet.workers.pipeline.context import PlanStats


def finite_or_none(x: float) -> float | None:
    """Ratios are undefined when a bound is 0 (every target at a vehicle's start): null."""
    return float(x) if math.isfinite(x) else None


def summary(
    mission: Mission,
    problem: assignment.Problem,
    solution: assignment.Solution,
    stats: PlanStats,
    planned: bool,
) -> dict[str, Any]:
    """The result summary (README "Result summary") of ``solution``."""
    return {
        "algorithm": solution.algorithm,
        "seed": solution.seed,
        "objective": solution.objective,
        "objective_kind": solution.objective_kind,
        "total_time": solution.total_time,
        "makespan": solution.makespan,
        "lower_bound": solution.lower_bound,
        "q": finite_or_none(solution.q),
        "bound_method": solution.bound_method,
        "gap": finite_or_none(solution.gap),
        "optimal": solution.optimal,
        "paper_lower_bound": solution.paper_lower_bound,
        "paper_q": finite_or_none(solution.paper_q),
        "routes": solution.routes_by_id(problem),
        "start_time": start_time_text(mission.start_time),
        "time_dependent": mission.time_dependent,
        "warnings": data_warnings(mission, route_finishes(problem, solution.routes))
        if mission.time_dependent
        else [],
        "skipped": [problem.target_ids[t] for t in solution.skipped],
        "prizes_lost": solution.prizes_lost,
        "runtime_s": {
            "cost_matrix": stats.seconds,
            "assignment": solution.runtime_s,
            "cache_hit": planned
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
        "units": UNITS if mission.frame is None else GEO_UNITS,
        "crs": "local" if mission.frame is None else "EPSG:4326",
    }


def route_finishes(problem: assignment.Problem, routes: Sequence[Sequence[int]]) -> list[float]:
    """When each route with a target finishes, seconds after the mission start (departure,
    travel, waits, service and the final leg)."""
    return [route_schedule(problem, k, r).finish for k, r in enumerate(routes) if len(r)]


def data_warnings(mission: Mission, finishes: Sequence[float]) -> list[str]:
    """What the summary warns of: a mission whose latest route finish (``finishes``, seconds
    after the start) comes after the last time of a current that changes in time, past which
    the current is held at its last time (for a dataset: the data's last time step)."""
    times = mission.field_times
    if times is None or not finishes or max(finishes) <= times[-1]:
        return []
    end, last = max(finishes), times[-1]
    start = mission.start_time

    def when(seconds: float) -> str:
        utc = f" ({instant_after(start, seconds)})" if start is not None else ""
        return f"{seconds:.0f} s after the start{utc}"

    if mission.field_from_dataset and start is not None:
        data = f"the dataset's last time step, {instant_after(start, last)}"
    else:
        data = f"the current's last time, {when(last)}"
    return [
        f"the mission outlasts the current: its last route finishes {when(end)}, after "
        f"{data}; the current is held as it is then for the rest of the mission"
    ]


def collection(
    mission: Mission,
    problem: assignment.Problem,
    legs: Sequence[Sequence[planning.Route]],
    routes: Sequence[Sequence[int]],
    summary_: dict[str, Any],
) -> dict[str, Any]:
    """The contract's FeatureCollection, in WGS 84 lon/lat for a geographic mission; a
    scheduled mission's routes shifted by their launch times and waits."""
    out = feature_collection(
        mission.vehicle_records, mission.target_records, legs, routes, summary_
    )
    if problem.scheduled or mission.start_time is not None:
        plans = [route_schedule(problem, k, r) for k, r in enumerate(routes)]
        apply_schedule(
            out,
            {problem.vehicle_ids[k]: list(p.waits) for k, p in enumerate(plans)},
            {problem.vehicle_ids[k]: p.departure for k, p in enumerate(plans)},
            mission.start_time,
        )
    if mission.frame is not None:
        frames.to_wgs84(out, mission.frame, mission.geographic_input)
    return out
