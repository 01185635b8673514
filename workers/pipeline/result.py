"""A solved mission as the contract's result: the summary and the route FeatureCollection."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from driftfleet.schemas.result import GEO_UNITS, UNITS
from driftfleet.workers import assignment, planning
from driftfleet.workers.geo import frames
from driftfleet.workers.mission import Mission
from driftfleet.workers.outputs.geojson import feature_collection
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
        "paper_lower_bound": solution.paper_lower_bound,
        "paper_q": finite_or_none(solution.paper_q),
        "routes": solution.routes_by_id(problem),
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


def collection(
    mission: Mission,
    legs: Sequence[Sequence[planning.Route]],
    routes: Sequence[Sequence[int]],
    summary_: dict[str, Any],
) -> dict[str, Any]:
    """The contract's FeatureCollection, in WGS 84 lon/lat for a geographic mission."""
    out = feature_collection(
        mission.vehicle_records, mission.target_records, legs, routes, summary_
    )
    if mission.frame is not None:
        frames.to_wgs84(out, mission.frame, mission.geographic_input)
    return out
