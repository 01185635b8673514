"""Scheduled route properties: the built GeoJSON shifted by release times and waits matches
the assignment's schedule, and eta_utc follows start_time."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime

import numpy as np
from driftfleet.workers.assignment import Problem
from driftfleet.workers.assignment.solution import route_schedule
from driftfleet.workers.outputs.geojson import feature_collection
from driftfleet.workers.outputs.schedule import apply_schedule
from driftfleet.workers.planning import Route


def leg(a: list[float], b: list[float], seconds: float) -> Route:
    # A straight leg with a midpoint, so a waypoint lies strictly inside each leg.
    pts = np.array([a, [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2], b], dtype=float)
    return Route(pts, np.array([0.0, seconds / 2, seconds]), np.full(3, np.nan), seconds)


def test_shifted_properties_match_the_schedule() -> None:
    times = np.array([[0.0, 50.0], [50.0, 0.0], [100.0, 120.0]])
    problem = replace(
        Problem(
            times, ("T1", "T2"), ("V1",), (("A",), ("A",)), ("A",), np.array([0]), np.zeros((1, 2))
        ),
        earliest=np.array([200.0, 250.0]),
        release=np.array([30.0]),
        service=np.array([10.0, 5.0]),
    )
    plan = route_schedule(problem, 0, [0, 1])
    vehicles = [{"id": "V1", "capability": "A", "position": [0, 0]}]
    targets = [
        {"id": "T1", "position": [100, 0], "demands": ["A"], "service_time": 10.0},
        {"id": "T2", "position": [150, 0], "demands": ["A"], "service_time": 5.0},
    ]
    legs = [[leg([0, 0], [100, 0], 100.0), leg([100, 0], [150, 0], 50.0)]]
    fc = feature_collection(vehicles, targets, legs, [[0, 1]], {})
    start = datetime(2026, 6, 1, 6, tzinfo=UTC)
    apply_schedule(fc, {"V1": list(plan.waits)}, {"V1": 30.0}, start)
    props = fc["features"][0]["properties"]
    assert props["waits"] == [70.0, 0.0]
    assert props["arrival"] == list(plan.arrivals)
    assert props["departure"] == [210.0, 265.0]
    assert props["travel_time"] == plan.duration
    # Start, mid-leg, T1 (arrival), mid-leg, T2 (arrival).
    assert props["eta"] == [30.0, 80.0, 130.0, 235.0, 260.0]
    assert props["eta_utc"][0] == "2026-06-01T06:00:30Z"
    assert props["eta_utc"][-1] == "2026-06-01T06:04:20Z"
