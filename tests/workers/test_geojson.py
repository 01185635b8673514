"""Degenerate routes are still valid geometries: a Point when the vehicle never moves, else a
LineString whose consecutive positions differ."""

from __future__ import annotations

import itertools

import numpy as np
import shapely.geometry
from driftfleet.workers.outputs.geojson import distinct_waypoints

import driftfleet
from tests.conftest import small_scenario
from tests.geojson_check import assert_valid_result


def _route(fc: object, vehicle: str) -> dict:
    data = fc.model_dump(mode="json")  # type: ignore[attr-defined]
    return next(f for f in data["features"] if f["properties"].get("vehicle") == vehicle)


def test_a_target_at_the_vehicles_own_position_is_a_point() -> None:
    scenario = small_scenario()
    scenario["targets"] = [{"id": "T1", "position": [100, 100], "demands": ["A"]}]
    scenario["vehicles"] = [scenario["vehicles"][0]]  # V1 at (100, 100)
    fc = driftfleet.solve(scenario)
    route = _route(fc, "V1")
    assert route["properties"]["role"] == "route" and route["properties"]["targets"] == ["T1"]
    assert route["geometry"] == {"type": "Point", "coordinates": [100.0, 100.0]}
    assert shapely.geometry.shape(route["geometry"]).is_valid
    assert route["properties"]["eta"] == [route["properties"]["travel_time"]]
    assert_valid_result(fc.model_dump(mode="json"), scenario)


def test_two_targets_at_one_spot_give_no_zero_length_segment() -> None:
    scenario = small_scenario()
    scenario["targets"] = [
        {"id": "T1", "position": [100, 100], "demands": ["A"]},
        {"id": "T2", "position": [600, 700], "demands": ["A"]},
        {"id": "T3", "position": [600, 700], "demands": ["A"]},
    ]
    scenario["vehicles"] = [scenario["vehicles"][0]]
    fc = driftfleet.solve(scenario)
    route = _route(fc, "V1")
    line = route["geometry"]["coordinates"]
    assert route["geometry"]["type"] == "LineString" and len(line) >= 2
    assert all(a != b for a, b in itertools.pairwise(line))
    assert shapely.geometry.shape(route["geometry"]).is_valid
    assert len(route["properties"]["eta"]) == len(line)
    assert_valid_result(fc.model_dump(mode="json"), scenario)


def test_distinct_waypoints_keeps_the_last_of_each_run() -> None:
    points = np.array([[0, 0], [0, 0], [1, 0], [1, 0], [1, 0], [2, 0]], dtype=float)
    eta = np.array([0, 1, 2, 3, 4, 5], dtype=float)
    heading = np.array([9, 0.1, 9, 9, 0.2, np.nan])
    p, e, h = distinct_waypoints(points, eta, heading)
    assert p.tolist() == [[0, 0], [1, 0], [2, 0]]
    assert e.tolist() == [1, 4, 5] and h[:2].tolist() == [0.1, 0.2]
