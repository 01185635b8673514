"""Map wire models (schemas) to the pure packages' inputs, and results back to wire dicts.

This is the one place where pydantic models meet numpy arrays and frozen dataclasses, so the
pure packages never see pydantic and the schemas never see numpy.
"""

from __future__ import annotations

import math

import numpy as np

from driftfleet.schemas.scenario import (
    GridField,
    LinearField,
    PlanningInputs,
    PolygonObstacle,
    RectangleObstacle,
    Scenario,
    UniformField,
)
from driftfleet.workers import planning


def planning_spec(scenario: Scenario | PlanningInputs) -> planning.PlanningSpec:
    """The planner's view of a scenario that has a field (no caller-given cost matrix)."""
    assert scenario.field is not None, "schemas guarantee a field without a cost matrix"
    r = scenario.region
    return planning.PlanningSpec(
        region=planning.Region(r.x_min, r.y_min, r.x_max, r.y_max),
        cell_size=scenario.grid.cell_size,
        stencil=scenario.grid.stencil,
        field=_field(scenario.field),
        obstacles=tuple(_obstacle(o) for o in scenario.obstacles),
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
    return np.array([t.position for t in scenario.targets], dtype=float).reshape(-1, 2)


def vehicle_points(scenario: Scenario) -> np.ndarray:
    return np.array([v.position for v in scenario.vehicles], dtype=float).reshape(-1, 2)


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
