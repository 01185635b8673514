"""The one conversion: a validated scenario becomes a frozen `Mission`.

This is the one place where pydantic models meet numpy arrays and frozen dataclasses, so the
pure packages never see pydantic and the schemas never see numpy. Every position (targets,
vehicles, recovery points) goes through the scenario's frame here, once.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from driftfleet.schemas.scenario import (
    DatasetField,
    PlanningInputs,
    Scenario,
    end_node,
    start_time_text,
)
from driftfleet.workers.geo import frames, world
from driftfleet.workers.geo.datasets import DatasetStore
from driftfleet.workers.mission import Mission


def mission_of(scenario: Scenario, datasets: DatasetStore | None = None) -> Mission:
    """The mission of a validated scenario: positions in planning metres, speed profiles,
    service times, endurances, recovery points and the planner's spec (or the caller's
    travel times); ``datasets`` holds the current datasets a ``dataset`` field may name.

    Raises
    ------
    PlanningError
        A target or vehicle inside a GeoJSON obstacle or on a dataset's land.
    """
    given = scenario.cost_matrix is not None
    # Given times are the vehicles' own: one layer whatever their speeds.
    speeds = () if given else tuple(sorted({v.speed for v in scenario.vehicles}))
    ends, end_index = _end_points(scenario)
    if not given:
        frames.check_positions(scenario, datasets)
    dump = scenario.model_dump(mode="json", include={"targets", "vehicles"})
    windows = scenario.time_windows()
    return Mission(
        target_ids=tuple(t.id for t in scenario.targets),
        vehicle_ids=tuple(v.id for v in scenario.vehicles),
        demands=tuple(tuple(t.demands) for t in scenario.targets),
        capabilities=tuple(v.capability for v in scenario.vehicles),
        targets=_points(scenario, [t.position for t in scenario.targets]),
        vehicles=_points(scenario, [v.position for v in scenario.vehicles]),
        speeds=speeds,
        profiles=np.array(
            [speeds.index(v.speed) if speeds else 0 for v in scenario.vehicles], dtype=np.int64
        ),
        service=np.array([t.service_time for t in scenario.targets], dtype=float).reshape(-1),
        endurance=np.array(
            [math.inf if v.endurance is None else v.endurance for v in scenario.vehicles],
            dtype=float,
        ).reshape(-1),
        earliest=np.array([w[0] for w in windows], dtype=float).reshape(-1),
        latest=np.array([w[1] for w in windows], dtype=float).reshape(-1),
        prize=np.array(scenario.prizes(), dtype=float).reshape(-1),
        release=np.array(scenario.releases(), dtype=float).reshape(-1),
        start_time=scenario.start_time,
        ends=ends,
        end_index=end_index,
        communication_range=scenario.communication_range,
        spec=None if given else world.planning_spec(scenario, datasets),
        planning_inputs=None if given else planning_inputs(scenario),
        given_times=given_times(scenario) if given else None,
        given_end_times=given_end_times(scenario) if given else None,
        frame=scenario.frame,
        geographic_input=scenario.crs == "EPSG:4326",
        target_records=tuple(dump["targets"]),
        vehicle_records=tuple(dump["vehicles"]),
    )


def planning_inputs(scenario: Scenario | PlanningInputs) -> dict[str, Any]:
    """Exactly what determines the planner's graph, as canonical wire dicts (the cache key).

    The frame joins only when it is not the default, and a field's ``times`` only when given,
    so scenarios that do not use them keep their keys. A field's times are already seconds
    after the start; a dataset read in time depends on the start itself (which steps, and
    their times after it), so it joins then."""
    inputs = scenario.model_dump(mode="json", include={"region", "grid", "field", "obstacles"})
    if inputs["field"].get("times", ()) is None:
        del inputs["field"]["times"]
    if scenario.crs != "local" or scenario.origin is not None:
        inputs.update(crs=scenario.crs, origin=scenario.model_dump(mode="json")["origin"])
    if isinstance(scenario.field, DatasetField) and scenario.field.varying:
        inputs["start_time"] = start_time_text(scenario.start_time)
    return inputs


def _points(scenario: Scenario, positions: list[Any]) -> np.ndarray:
    """Positions in the scenario's frame as ``(k, 2)`` planning metres."""
    return frames.to_local(scenario, np.array(positions, dtype=float).reshape(-1, 2))


def _end_points(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Distinct recovery points ``(E, 2)`` in planning metres and each vehicle's index into
    them (-1: open route)."""
    points: list[tuple[float, float]] = []
    index = []
    for v in scenario.vehicles:
        if v.end is None:
            index.append(-1)
            continue
        if v.end not in points:
            points.append(v.end)
        index.append(points.index(v.end))
    return _points(scenario, points), np.array(index, dtype=np.int64)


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
