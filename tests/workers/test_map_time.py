"""Time on the map (`workers.outputs.map_time` and the time layers of `map_layers`): a current
that changes in time drawn at several times, and where each vehicle is at a time."""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
import pytest
from driftfleet.workers import planning
from driftfleet.workers.outputs import map_time
from driftfleet.workers.outputs.map_layers import map_layers
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.map_cases import (
    GULF_CURRENTS,
    TIDE,
    dataset_case,
    geographic_case,
    local_case,
    tide_case,
)


def routed(layers: dict[str, Any]) -> list[dict[str, Any]]:
    return [r for r in layers["routes"] if r["track"] is not None and len(r["coordinates"]) > 1]


def test_a_tide_is_drawn_at_its_own_times_within_the_mission() -> None:
    scenario, result = tide_case()
    assert result["summary"]["time_dependent"] is True
    layers = map_layers(scenario, result)
    assert layers["time_dependent"] is True
    field = layers["field"]
    end = max(r["track"]["times"][-1] for r in routed(layers))
    assert end > 600  # the mission sees the tide turn
    assert field["times"] == [0.0, 300.0, 600.0, pytest.approx(end)]
    assert len(field["frames"]) == 4
    # East, slack, west, and held west after the last time: four frames, three different.
    assert [set(f["u"]) for f in field["frames"]] == [{0.3}, {0.0}, {-0.3}, {-0.3}]
    assert all(set(f["v"]) == {0.0} for f in field["frames"])
    assert all(len(f["u"]) == len(field["points"]) == 21 * 21 for f in field["frames"])
    # Without a time the arrows are the mission start's; the scale spans every frame.
    assert field["t"] == 0.0 and field["u"] == field["frames"][0]["u"]
    assert field["speed_min"] == 0.0 and field["speed_max"] == pytest.approx(0.3)


@pytest.mark.parametrize(
    ("at", "u"), [(0, 0.3), (150, 0.15), (300, 0.0), (450, -0.15), (9e3, -0.3)]
)
def test_the_arrows_at_a_time_are_the_tide_then(at: float, u: float) -> None:
    layers = map_layers(*tide_case(), at=at)
    field = layers["field"]
    assert field["t"] == at
    assert np.allclose(field["u"], u, atol=1e-9) and np.allclose(field["v"], 0.0)
    # The frames (for the page's slider) do not depend on the time drawn.
    assert [set(f["u"]) for f in field["frames"]] == [{0.3}, {0.0}, {-0.3}, {-0.3}]


def test_positions_at_a_time_are_where_the_route_eta_says() -> None:
    scenario, result = tide_case()
    layers = map_layers(scenario, result)
    assert routed(layers)
    for r in routed(layers):
        coords, eta = r["coordinates"], r["etas"]
        for k, e in enumerate(eta):  # at each waypoint at its ETA
            assert map_time.position_at(r["track"], coords[0], e) == pytest.approx(coords[k])
        for k in range(len(eta) - 1):  # halfway in time is halfway along a segment
            mid = map_time.position_at(r["track"], coords[0], 0.5 * (eta[k] + eta[k + 1]))
            assert mid == pytest.approx(0.5 * (np.asarray(coords[k]) + coords[k + 1]))
        # Before the start and after the finish: at the ends.
        assert map_time.position_at(r["track"], coords[0], -10) == coords[0]
        assert map_time.position_at(r["track"], coords[0], eta[-1] + 1e4) == coords[-1]
    # map_layers(at=T) gives every vehicle's position then, idle vehicles at their start.
    t = 500.0
    at = map_layers(scenario, result, at=t)["at"]
    assert at["t"] == t
    assert [p["vehicle"] for p in at["positions"]] == [v["id"] for v in scenario["vehicles"]]
    for p, r in zip(at["positions"], layers["routes"], strict=True):
        assert p["colour"] == r["colour"]
        assert p["position"] == pytest.approx(
            map_time.position_at(r["track"], r["coordinates"][0], t)
        )
        if r["track"] is None:
            assert p["position"] == r["coordinates"][0]


def test_a_service_time_holds_the_vehicle_at_its_target() -> None:
    # Waypoint ETAs alone would creep along the next segment during the service.
    props = {"eta": [0.0, 100.0, 260.0], "arrival": [100.0], "departure": [160.0]}
    line = [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]]
    track = map_time.track(props, line)
    assert track == {
        "times": [0.0, 100.0, 160.0, 260.0],
        "points": [line[0], *line[1:2] * 2, line[2]],
    }
    assert map_time.position_at(track, line[0], 130.0) == [100.0, 0.0]
    assert map_time.position_at(track, line[0], 210.0) == [100.0, 50.0]


def test_holding_station_dropped_as_a_repeat_is_put_back() -> None:
    # A leg that holds station keeps only its set-off waypoint (601 s): the vehicle reached
    # the target at 153.8 s and stays there until then.
    props = {"eta": [0.0, 601.0, 1495.0], "arrival": [153.8, 1495.0], "departure": [213.8, 1495.0]}
    line = [[500.0, 200.0], [200.0, 200.0], [1900.0, 200.0]]
    track = map_time.track(props, line)
    assert track is not None and track["times"] == [0.0, 153.8, 601.0, 1495.0]
    assert map_time.position_at(track, line[0], 76.9) == pytest.approx([350.0, 200.0])
    for t in (153.8, 400.0, 601.0):
        assert map_time.position_at(track, line[0], t) == [200.0, 200.0]
    assert map_time.position_at(track, line[0], 1048.0) == pytest.approx([1050.0, 200.0])


def test_a_mission_that_holds_station_in_the_tide_is_drawn_holding() -> None:
    # Against a 0.95 m/s ebb a 1 m/s vehicle waits at T1 for the flood at 601 s to reach T2.
    import driftfleet

    scenario = {
        "name": "hold for the flood",
        "region": {"x_min": 0, "y_min": 0, "x_max": 2000, "y_max": 400},
        "grid": {"cell_size": 100},
        "field": {
            "kind": "uniform",
            "times": [0, 600, 601],
            "velocity": [[-0.95, 0], [-0.95, 0], [0.9, 0]],
        },
        "vehicles": [{"id": "V1", "position": [500, 200], "capability": "A", "speed": 1.0}],
        "targets": [
            {"id": "T1", "position": [200, 200], "demands": ["A"], "service_time": 60},
            {"id": "T2", "position": [1900, 200], "demands": ["A"]},
        ],
    }
    result = driftfleet.solve(scenario).model_dump(mode="json")
    (route,) = [f["properties"] for f in result["features"] if f["properties"]["role"] == "route"]
    assert route["targets"] == ["T1", "T2"]
    arrival, set_off = route["arrival"][0], route["eta"][1]
    assert set_off > route["departure"][0] + 100  # it held station after the service
    for t in (arrival, 0.5 * (arrival + set_off), set_off):
        at = map_layers(scenario, result, at=t)["at"]["positions"][0]["position"]
        assert at == pytest.approx([200.0, 200.0], abs=1e-6), t


def test_a_frozen_map_has_no_frames_and_still_places_vehicles() -> None:
    scenario, result = local_case()
    plain = map_layers(scenario, result)
    assert plain["time_dependent"] is False and "frames" not in plain["field"]
    assert "at" not in plain
    later = map_layers(scenario, result, at=200.0)
    assert later["field"] == plain["field"]  # the same current at every time
    r = routed(plain)[0]
    (p,) = [p for p in later["at"]["positions"] if p["vehicle"] == r["vehicle"]]
    assert p["position"] == pytest.approx(
        map_time.position_at(r["track"], r["coordinates"][0], 200)
    )


def test_frame_times_are_bounded_and_span_the_mission() -> None:
    assert map_time.frame_times([0.0], 1000.0) == [0.0]  # a current that does not change
    assert map_time.frame_times([0.0, 60.0], 0.0) == [0.0]  # nobody moves
    assert map_time.frame_times([-50.0, 100.0, 2000.0], 900.0) == [0.0, 100.0, 900.0]
    assert map_time.frame_times([3600.0, 7200.0], 900.0) == [0.0, 900.0]  # held before
    many = map_time.frame_times(np.arange(0.0, 5000.0, 10.0).tolist(), 1200.0)
    assert len(many) == map_time.MAX_FRAMES
    assert many == pytest.approx(np.linspace(0.0, 1200.0, map_time.MAX_FRAMES))


def test_a_field_with_many_times_stays_within_the_frame_bound() -> None:
    scenario, result = tide_case()
    times = np.arange(0.0, 2000.0, 2.0)  # a thousand times, the schema's limit
    scenario["field"] = {
        "kind": "uniform",
        "times": times.tolist(),
        "velocity": [[0.3 * np.cos(t / 200.0), 0.3 * np.sin(t / 200.0)] for t in times],
    }
    field = map_layers(scenario, result)["field"]
    assert len(field["frames"]) == len(field["times"]) == map_time.MAX_FRAMES
    # The worst-case payload docs/maps.md states: 48 frames of 441 arrows.
    size = len(json.dumps(field, separators=(",", ":")))
    assert size < 400_000, size
    # Frames between the field's own times are the field interpolated there.
    t = field["times"][5]
    expected = [0.3 * np.cos(t / 200.0), 0.3 * np.sin(t / 200.0)]
    assert field["frames"][5]["u"][0] == pytest.approx(expected[0], abs=2e-3)
    assert field["frames"][5]["v"][0] == pytest.approx(expected[1], abs=2e-3)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1000, 1000), min_size=1, max_size=6, unique=True),
    st.floats(-1500, 1500),
)
def test_interpolate_is_the_planning_fields_time_interpolation(
    knots: list[float], t: float
) -> None:
    knots = sorted(knots)
    rng = np.random.default_rng(len(knots))
    values = rng.normal(size=(len(knots), 3, 2))
    got = map_time.interpolate(np.asarray(knots), values, t)
    if len(knots) == 1:
        assert np.array_equal(got, values[0])
        return
    field = planning.TimeVaryingField(
        times=tuple(knots),
        frames=tuple(planning.UniformField((float(v[0, 0]), float(v[0, 1]))) for v in values),
    )
    assert got[0] == pytest.approx(field.sample_at(np.zeros((1, 2)), t)[0], abs=1e-9)


def test_a_geographic_tide_is_drawn_in_east_north_at_lon_lat_points() -> None:
    scenario, result = geographic_case()
    scenario["field"] = copy.deepcopy(TIDE)
    layers = map_layers(scenario, result, at=450.0)
    field = layers["field"]
    assert layers["crs"] == "EPSG:4326" and field["times"][:3] == [0.0, 300.0, 600.0]
    assert [set(f["u"]) for f in field["frames"][:3]] == [{0.3}, {0.0}, {-0.3}]
    assert np.allclose(field["u"], -0.15)
    x0, y0, x1, y1 = layers["extent"]
    for p in layers["at"]["positions"]:
        assert x0 <= p["position"][0] <= x1 and y0 <= p["position"][1] <= y1  # lon/lat


def test_a_geographic_linear_field_in_time_is_each_frame_turned_east_north() -> None:
    # Each frame is sampled in the planner's metres and turned to east/north, as the frozen
    # field of that time would be.
    scenario, result = geographic_case()
    first, last = [[3e-4, 0], [0, 3e-4]], [[0, -2e-4], [2e-4, 0]]
    scenario["field"] = {"kind": "linear", "times": [0, 100], "gradient": [first, last]}
    field = map_layers(scenario, result)["field"]
    for frame, gradient in zip(
        (field["frames"][0], field["frames"][-1]), (first, last), strict=True
    ):
        scenario["field"] = {"kind": "linear", "gradient": gradient}
        frozen = map_layers(scenario, result)["field"]
        assert frame["u"] == pytest.approx(frozen["u"], abs=1e-4)
        assert frame["v"] == pytest.approx(frozen["v"], abs=1e-4)


def test_a_dataset_read_in_time_is_drawn_step_by_step_on_its_water() -> None:
    # examples/gulf_currents.nc has two daily steps; from noon the current at the start is
    # halfway between them, and it is held at the second after it.
    scenario, result, store = dataset_case()
    steps = []
    for instant in ("2024-06-01T00:00:00Z", "2024-06-02T00:00:00Z"):
        frozen = copy.deepcopy(scenario)
        frozen["field"]["time"] = instant
        steps.append(map_layers(frozen, result, store)["field"])
    varying = copy.deepcopy(scenario)
    varying["field"]["time"] = "varying"
    varying["start_time"] = "2024-06-01T12:00:00Z"
    layers = map_layers(varying, result, store)
    field = layers["field"]
    assert layers["time_dependent"] is True and field["times"][:2] == [0.0, 43200.0]
    assert field["points"] == steps[0]["points"]  # the same water (land does not move)
    half = 0.5 * (np.asarray(steps[0]["u"]) + steps[1]["u"])
    assert field["frames"][0]["u"] == pytest.approx(half, abs=1e-4)
    assert field["frames"][1]["u"] == pytest.approx(steps[1]["u"], abs=1e-4)
    assert max(abs(a - b) for a, b in zip(steps[0]["u"], steps[1]["u"], strict=True)) > 0.01
    assert GULF_CURRENTS.exists() and layers["land"]
