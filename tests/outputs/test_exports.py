"""GPX and QGroundControl exports as their tools read them: the GPX 1.1 XSD, QGroundControl's
plan-file rules, and what each must say (targets, times, holds, platform, recovery point)."""

from __future__ import annotations

import copy
import math
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from typing import Any

import pytest
from driftfleet.schemas.result import FeatureCollection
from driftfleet.workers.outputs import exports

import driftfleet
from tests.export_checks import assert_valid_gpx, assert_valid_qgc_plan
from tests.geojson_check import assert_valid_result
from tests.helpers.scenarios import small_scenario

NS = {"g": "http://www.topografix.com/GPX/1/1"}
ORIGIN = [4.3, 43.2]
START = datetime(2026, 6, 1, 8, 0, tzinfo=UTC)


def mission() -> dict[str, Any]:
    """The small scenario on the Earth, V1 and V2 (underwater) recovered at [500, 950], T2
    served for 90 s."""
    sc = small_scenario(origin=ORIGIN)
    for v in sc["vehicles"][:2]:
        v["end"] = [500, 950]
        v["platform"] = "underwater"
    sc["vehicles"][2]["platform"] = "multirotor"
    sc["targets"][1]["service_time"] = 90.0
    return sc


@lru_cache(maxsize=1)
def _solved() -> dict[str, Any]:
    return driftfleet.solve(mission()).model_dump(mode="json")


@pytest.fixture
def result() -> dict[str, Any]:
    return copy.deepcopy(_solved())


def recovered(fc: dict[str, Any]) -> str:
    """The vehicle with a recovery point that has a route."""
    return next(v for v in ("V1", "V2") if fc["summary"]["routes"][v])


def _route(fc: dict[str, Any], vehicle: str) -> dict[str, Any]:
    return next(
        f
        for f in fc["features"]
        if f["properties"].get("role") == "route" and f["properties"]["vehicle"] == vehicle
    )


def test_the_mission_result_is_valid_geojson(result: dict[str, Any]) -> None:
    FeatureCollection.model_validate(result)
    assert_valid_result(
        driftfleet.solve(small_scenario()).model_dump(mode="json"), small_scenario()
    )
    obstacle = next(f for f in result["features"] if f["properties"]["role"] == "obstacle")
    assert (
        obstacle["geometry"]["type"] == "Polygon" and obstacle["properties"]["kind"] == "rectangle"
    )
    # On the Earth: lon/lat near the origin, not the rectangle's metres.
    lon, lat = obstacle["geometry"]["coordinates"][0][0]
    assert abs(lon - ORIGIN[0]) < 0.02 and abs(lat - ORIGIN[1]) < 0.02


def test_gpx_of_a_result_with_a_recovery_point(result: dict[str, Any]) -> None:
    text = exports.gpx(result)
    tree = assert_valid_gpx(text)
    # One waypoint per target: name its id, desc its demands.
    wpts = tree.findall("g:wpt", NS)
    assert [w.findtext("g:name", namespaces=NS) for w in wpts] == ["T1", "T2", "T3", "T4"]
    assert wpts[1].findtext("g:desc", namespaces=NS) == "A B"
    route = _route(result, recovered(result))
    rte = next(
        r
        for r in tree.findall("g:rte", NS)
        if r.findtext("g:name", namespaces=NS) == recovered(result)
    )
    points = rte.findall("g:rtept", NS)
    assert len(points) == len(route["geometry"]["coordinates"])
    names = [p.findtext("g:name", namespaces=NS) for p in points]
    for target in route["properties"]["targets"]:
        assert target in names
    assert names[-1] == f"{recovered(result)}-end"
    lon, lat = route["geometry"]["coordinates"][-1]
    assert float(points[-1].get("lon")) == pytest.approx(lon)
    assert float(points[-1].get("lat")) == pytest.approx(lat)
    # Without a start time there is no absolute time to give.
    assert all(p.find("g:time", NS) is None for p in points)


def test_gpx_route_points_carry_eta_utc_as_time(result: dict[str, Any]) -> None:
    for feature in result["features"]:
        p = feature["properties"]
        if p["role"] == "route":
            p["eta_utc"] = [
                None if e is None else (START + timedelta(seconds=e)).isoformat() for e in p["eta"]
            ]
    tree = assert_valid_gpx(exports.gpx(result))
    for rte in tree.findall("g:rte", NS):
        route = _route(result, rte.findtext("g:name", namespaces=NS))
        times = [p.findtext("g:time", namespaces=NS) for p in rte.findall("g:rtept", NS)]
        assert len(times) == len(route["properties"]["eta"])
        for text, eta in zip(times, route["properties"]["eta"], strict=True):
            got = datetime.fromisoformat(text.replace("Z", "+00:00"))
            assert abs((got - START).total_seconds() - eta) < 1.0


def test_qgc_plan_platform_firmware_hold_and_recovery(result: dict[str, Any]) -> None:
    route = _route(result, recovered(result))
    plan = exports.qgc_plan(result, recovered(result), "px4")
    assert_valid_qgc_plan(plan)
    m = plan["mission"]
    assert m["vehicleType"] == exports.VEHICLE_TYPES["underwater"] == 12
    assert m["firmwareType"] == exports.FIRMWARE_TYPES["px4"] == 12
    assert m["plannedHomePosition"][:2] == route["geometry"]["coordinates"][0][::-1]
    # The recovery point is the last item.
    last = m["items"][-1]["params"]
    assert [last[4], last[5]] == route["geometry"]["coordinates"][-1][::-1]
    # Holds equal the service times of the targets reached there.
    props = route["properties"]
    service = dict(
        zip(
            props["targets"],
            [d - a for a, d in zip(props["arrival"], props["departure"], strict=True)],
            strict=True,
        )
    )
    holds = sorted(i["params"][0] for i in m["items"] if i["params"][0] > 0)
    assert holds == sorted(s for s in service.values() if s > 0)
    ardupilot = exports.qgc_plan(result, recovered(result))
    assert ardupilot["mission"]["firmwareType"] == 3
    assert_valid_qgc_plan(ardupilot)


def test_every_routed_vehicle_exports_a_valid_plan_of_its_platform(result: dict[str, Any]) -> None:
    platforms = {v["id"]: v.get("platform", "surface") for v in mission()["vehicles"]}
    for vehicle in exports.routed_vehicles(result):
        plan = exports.qgc_plan(result, vehicle)
        assert_valid_qgc_plan(plan)
        assert plan["mission"]["vehicleType"] == exports.VEHICLE_TYPES[platforms[vehicle]]


def test_a_service_time_is_the_hold_of_the_targets_waypoint(result: dict[str, Any]) -> None:
    served_by = next(f["properties"]["visited_by"] for f in result["features"] if f["id"] == "T2")
    for vehicle in served_by.values():
        plan = exports.qgc_plan(result, vehicle)
        route = _route(result, vehicle)
        index = exports.target_vertices(route["properties"])
        k = next(i for i, ts in index.items() if "T2" in ts)
        assert plan["mission"]["items"][k - 1]["params"][0] == pytest.approx(90.0)


def test_unknown_firmware_and_local_results_are_refused(result: dict[str, Any]) -> None:
    with pytest.raises(exports.ExportError, match="firmware"):
        exports.qgc_plan(result, recovered(result), "inav")
    local = driftfleet.solve(small_scenario()).model_dump(mode="json")
    with pytest.raises(exports.ExportError, match="local metres"):
        exports.gpx(local)


def test_target_vertices_share_a_vertex_and_skip_the_recovery_leg() -> None:
    props = {
        "targets": ["A", "B"],
        "eta": [0.0, 10.0, 30.0],
        "arrival": [10.0, 10.0],
        "departure": [10.0, 10.0],
        "leg_times": [10.0, 0.0, 20.0],
    }
    assert exports.target_vertices(props) == {1: ["A", "B"]}
    # Results stored before `arrival` existed: leg times alone (the recovery leg ignored).
    del props["arrival"]
    assert exports.target_vertices(props) == {1: ["A", "B"]}


def test_heading_deg_is_compass_degrees(result: dict[str, Any]) -> None:
    from driftfleet.workers.outputs.scenario_layers import compass_degrees

    assert compass_degrees([0.0, math.pi / 2, math.pi, -math.pi / 2, None]) == [
        90.0,
        0.0,
        270.0,
        180.0,
        None,
    ]
    route = _route(result, recovered(result))["properties"]
    assert route["heading_deg"][-1] is None and len(route["heading_deg"]) == len(route["eta"])
