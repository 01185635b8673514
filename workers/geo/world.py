"""The world the planner sees: a scenario's region, grid, current field and obstacles as one
`planning.PlanningSpec` in planning metres (projected and masked where the scenario is
geographic, has a dataset field or GeoJSON obstacles)."""

from __future__ import annotations

from typing import Any

import numpy as np
from driftfleet.schemas.scenario import (
    DatasetField,
    GeoJSONObstacle,
    GridField,
    LinearField,
    PlanningInputs,
    PolygonObstacle,
    RectangleObstacle,
    Scenario,
    UniformField,
    field_seconds,
)
from driftfleet.workers import planning
from driftfleet.workers.geo import frames
from driftfleet.workers.geo.datasets import DatasetStore


def planning_spec(
    scenario: Scenario | PlanningInputs, datasets: DatasetStore | None = None
) -> planning.PlanningSpec:
    """The planner's view of a scenario that has a field (no caller-given cost matrix), in
    planning metres; ``datasets`` holds the current datasets a ``dataset`` field may name."""
    assert scenario.field is not None, "schemas guarantee a field without a cost matrix"
    geographic = scenario.crs == "EPSG:4326"
    kept = tuple(
        _obstacle(o)
        for o in scenario.obstacles
        if not geographic and not isinstance(o, GeoJSONObstacle)
    )
    field = None if isinstance(scenario.field, DatasetField) else _field(scenario.field)
    if frames.needs_mask(scenario):
        return frames.planning_spec(scenario, field, kept, datasets)
    assert field is not None
    r = scenario.region
    return planning.PlanningSpec(
        region=planning.Region(r.x_min, r.y_min, r.x_max, r.y_max),
        cell_size=scenario.grid.cell_size,
        stencil=scenario.grid.stencil,
        field=field,
        obstacles=kept,
        planner=scenario.grid.planner,
    )


def _field(field: UniformField | LinearField | GridField) -> planning.Field:
    """The planning field: frozen without ``times`` or with one time (the same field either
    way), else a `planning.TimeVaryingField` of one frozen frame per time."""
    values = {name: getattr(field, name) for name in field.PER_TIME}
    times = field_seconds(field)
    if times is None:
        return _frame(field, values)
    frames = tuple(
        _frame(field, {name: per_time[k] for name, per_time in values.items()})
        for k in range(len(times))
    )
    if len(frames) == 1:
        return frames[0]
    return planning.TimeVaryingField(times=times, frames=frames)


def _frame(
    field: UniformField | LinearField | GridField, values: dict[str, Any]
) -> planning.FrozenField:
    """The frozen planning field of ``field``'s kind with ``values`` (one time's)."""
    if isinstance(field, UniformField):
        return planning.UniformField(velocity=values["velocity"])
    if isinstance(field, LinearField):
        return planning.LinearField(gradient=values["gradient"], offset=values["offset"])
    return planning.GridField(
        origin=field.origin,
        spacing=field.spacing,
        u=np.asarray(values["u"], dtype=float),
        v=np.asarray(values["v"], dtype=float),
    )


def _obstacle(obstacle: RectangleObstacle | PolygonObstacle) -> planning.Obstacle:
    if isinstance(obstacle, RectangleObstacle):
        return planning.Rectangle(x=obstacle.x, y=obstacle.y)
    return planning.Polygon(vertices=tuple(obstacle.vertices))
