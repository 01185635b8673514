"""Map wire models (schemas) to the pure packages' inputs, and results back to wire dicts.

This is the one place where pydantic models meet numpy arrays and frozen dataclasses, so the
pure packages never see pydantic and the schemas never see numpy.
"""

from __future__ import annotations

import math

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
    end_node,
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
    if isinstance(field, UniformField):
        return planning.UniformField(velocity=field.velocity)
    if isinstance(field, LinearField):
        return planning.LinearField(gradient=field.gradient, offset=field.offset)
    return planning.GridField(
        origin=field.origin,
        spacing=field.spacing,
        u=np.asarray(field.u, dtype=float),
        v=np.asarray(field.v, dtype=float),
    )


def _obstacle(obstacle: RectangleObstacle | PolygonObstacle) -> planning.Obstacle:
    if isinstance(obstacle, RectangleObstacle):
        return planning.Rectangle(x=obstacle.x, y=obstacle.y)
    return planning.Polygon(vertices=tuple(obstacle.vertices))


def target_points(scenario: Scenario) -> np.ndarray:
    """Target positions in planning metres."""
    return frames.to_local(scenario, np.array([t.position for t in scenario.targets], dtype=float))


def vehicle_points(scenario: Scenario) -> np.ndarray:
    """Vehicle positions in planning metres."""
    return frames.to_local(scenario, np.array([v.position for v in scenario.vehicles], dtype=float))


def speed_profiles(scenario: Scenario) -> tuple[tuple[float, ...], np.ndarray]:
    """Distinct vehicle speeds (sorted) and each vehicle's index into them."""
    speeds = tuple(sorted({v.speed for v in scenario.vehicles}))
    profiles = np.array([speeds.index(v.speed) for v in scenario.vehicles], dtype=np.int64)
    return speeds, profiles


def given_times(scenario: Scenario) -> np.ndarray:
    """The caller's cost matrix as (1, n+m, n): rows targets then vehicles, columns targets.

    Unreachable (null) pairs become inf. The caller may list nodes in any order.
    """
    assert scenario.cost_matrix is not None
    cm = scenario.cost_matrix
    index = {node: i for i, node in enumerate(cm.nodes)}
    order = [index[t.id] for t in scenario.targets] + [index[v.id] for v in scenario.vehicles]
    full = np.array(
        [[math.inf if x is None else float(x) for x in row] for row in cm.times], dtype=float
    )
    n = len(scenario.targets)
    return full[np.ix_(order, order[:n])][None, :, :]


def service_times(scenario: Scenario) -> np.ndarray:
    """(n,) each target's service time, s."""
    return np.array([t.service_time for t in scenario.targets], dtype=float).reshape(-1)


def endurances(scenario: Scenario) -> np.ndarray:
    """(m,) each vehicle's endurance, s; inf where none is set."""
    return np.array(
        [math.inf if v.endurance is None else v.endurance for v in scenario.vehicles], dtype=float
    ).reshape(-1)


def end_points(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Distinct recovery points (E, 2) and each vehicle's index into them (-1: open route)."""
    points: list[tuple[float, float]] = []
    index = []
    for v in scenario.vehicles:
        if v.end is None:
            index.append(-1)
            continue
        if v.end not in points:
            points.append(v.end)
        index.append(points.index(v.end))
    return np.array(points, dtype=float).reshape(-1, 2), np.array(index, dtype=np.int64)


def given_end_times(scenario: Scenario) -> np.ndarray:
    """(m, n) from the caller's cost matrix: target j to vehicle k's ``<id>:end`` node, inf
    for null; 0 for a vehicle without an end (an open route)."""
    assert scenario.cost_matrix is not None
    cm = scenario.cost_matrix
    index = {node: i for i, node in enumerate(cm.nodes)}
    rows = [index[t.id] for t in scenario.targets]
    out = np.zeros((len(scenario.vehicles), len(rows)))
    for k, v in enumerate(scenario.vehicles):
        if v.end is not None:
            col = index[end_node(v)]
            out[k] = [math.inf if cm.times[i][col] is None else cm.times[i][col] for i in rows]
    return out
