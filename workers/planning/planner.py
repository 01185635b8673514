"""The two planners behind one interface: ``spec.planner`` picks the graph, and the
time-to-go fields, leg starts and routes dispatch on it.

``"anyangle"`` (the default, ``anyangle``) searches any-angle routes; ``"stencil"`` is the
stencil-graph Dijkstra of ``graph`` / ``time_to_go`` (8 directions: the paper's method). Both
give ``TargetFields`` of the same shape, so caching, fan-out and re-plans do not care which.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from driftfleet.workers.planning import time_to_go
from driftfleet.workers.planning.anyangle import (
    AnyAngleGrid,
    build_anyangle,
    field_arrays,
    leg_arrays,
    origin_field_arrays,
    out_leg_arrays,
)
from driftfleet.workers.planning.graph import StencilGraph, build_graph
from driftfleet.workers.planning.grid import CellGrid, PlanningSpec
from driftfleet.workers.planning.time_to_go import LegChoices, TargetFields

Planner = StencilGraph | AnyAngleGrid


def build_planner(spec: PlanningSpec, speed: float, grid: CellGrid | None = None) -> Planner:
    """The stencil graph or the any-angle raster of ``spec`` for water speed ``speed``."""
    if spec.planner == "stencil":
        return build_graph(spec, speed)
    return build_anyangle(spec, speed, grid)


def target_fields(planner: Planner, target_points: np.ndarray) -> TargetFields:
    """Time-to-go fields for ``target_points`` (k, 2), fields independent per target.

    Raises
    ------
    PlanningError
        If a point is outside the region or in a blocked cell (path
        ``("targets", i, "position")``, ``i`` local to this call).
    """
    if isinstance(planner, StencilGraph):
        return time_to_go.target_fields(planner, target_points)
    return _anyangle_fields(planner, target_points, "targets", field_arrays)


def _anyangle_fields(
    planner: AnyAngleGrid,
    points_in: np.ndarray,
    kind: str,
    search: Callable[[AnyAngleGrid, np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> TargetFields:
    points = np.array(points_in, dtype=float).reshape(-1, 2)
    time_to_go.check_in_free_cells(planner, points, kind)
    times, parent = search(planner, points)
    for arr in (times, parent, points):
        arr.setflags(write=False)
    return TargetFields(times, parent, points)


def leg_choices(planner: Planner, fields: TargetFields, source_points: np.ndarray) -> LegChoices:
    """How every leg from ``source_points`` to the targets of ``fields`` starts."""
    if isinstance(planner, StencilGraph):
        return time_to_go.leg_choices(planner, fields, source_points)
    src = np.asarray(source_points, dtype=float).reshape(-1, 2)
    time_to_go.check_in_free_cells(planner, src, "sources")
    times, first, join, direct = leg_arrays(
        planner, fields.times, fields.next_hop, fields.points, src
    )
    return LegChoices(times, first, join, direct)


def times_from(planner: Planner, fields: TargetFields, source_points: np.ndarray) -> np.ndarray:
    """Time (s) from each exact source point (s, 2) to each target of ``fields``: (s, k);
    zero when a source is its target, ``inf`` for an unreachable pair.

    Raises
    ------
    PlanningError
        If a source is outside the region or in a blocked cell (path ``("sources", i,
        "position")``).
    """
    return leg_choices(planner, fields, source_points).times


def origin_fields(planner: Planner, origin_points: np.ndarray) -> TargetFields:
    """Forward fields: the time from each of the ``(k, 2)`` ``origin_points`` to every cell
    (any-angle planner only), for the legs out of a vehicle's start: one search per vehicle
    gives its legs to every target, so moving a vehicle costs one search, not one per target.

    Raises
    ------
    PlanningError
        If a point is outside the region or in a blocked cell (path ``("sources", i,
        "position")``).
    """
    if not isinstance(planner, AnyAngleGrid):
        raise TypeError("forward fields are an any-angle planner feature")
    return _anyangle_fields(planner, origin_points, "sources", origin_field_arrays)


def times_to(planner: AnyAngleGrid, fields: TargetFields, target_points: np.ndarray) -> np.ndarray:
    """Time (s) from each origin of the forward ``fields`` to each exact target point (k, 2):
    (s, k), the refined legs ``route_from`` replays; ``inf`` for an unreachable pair.

    Raises
    ------
    PlanningError
        If a target is outside the region or in a blocked cell (path ``("targets", i,
        "position")``).
    """
    tgt = np.asarray(target_points, dtype=float).reshape(-1, 2)
    time_to_go.check_in_free_cells(planner, tgt, "targets")
    return out_leg_arrays(planner, fields.times, fields.next_hop, fields.points, tgt)
