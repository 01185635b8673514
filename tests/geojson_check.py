"""RFC 7946 checks of a result FeatureCollection, shared by several tests."""

from __future__ import annotations

import itertools
import math
from typing import Any

import pytest
import shapely.geometry
from driftfleet.schemas.result import FeatureCollection


def assert_valid_result(fc: dict[str, Any], scenario: dict[str, Any]) -> None:
    FeatureCollection.model_validate(fc)
    assert fc["type"] == "FeatureCollection"
    assert "properties" not in fc, "RFC 7946: no properties member on a FeatureCollection"
    targets = {t["id"]: t for t in scenario["targets"]}
    vehicles = {v["id"]: v for v in scenario["vehicles"]}
    seen_vehicles, seen_targets = set(), set()
    obstacles = 0
    for feature in fc["features"]:
        assert feature["type"] == "Feature"
        geometry = shapely.geometry.shape(feature["geometry"])
        assert geometry.is_valid
        if feature["properties"]["role"] == "obstacle":
            # RFC 7946 3.1.6: closed rings, the exterior counter-clockwise.
            assert feature["geometry"]["type"] in ("Polygon", "MultiPolygon")
            assert geometry.area > 0
            polygons = [geometry] if geometry.geom_type == "Polygon" else list(geometry.geoms)
            assert all(p.exterior.is_ccw for p in polygons)
            if feature["properties"]["source"] == "scenario":
                assert feature["properties"]["obstacle"] == obstacles
                obstacles += 1
            continue
        coords = feature["geometry"]["coordinates"]
        flat = [coords] if feature["geometry"]["type"] == "Point" else coords
        assert all(math.isfinite(c) for point in flat for c in point)
        props = feature["properties"]
        if props["role"] == "target":
            seen_targets.add(props["target"])
            assert list(coords) == [float(c) for c in targets[props["target"]]["position"]]
        else:
            seen_vehicles.add(props["vehicle"])
            start = [float(c) for c in vehicles[props["vehicle"]]["position"]]
            if props["role"] == "route":
                line = coords if feature["geometry"]["type"] == "LineString" else [coords]
                # Degenerate routes (every target at the start) are Points; lines never
                # repeat a position, so every segment has a length.
                assert all(a != b for a, b in itertools.pairwise(line))
                assert line[0] == start
                last_target = targets[props["targets"][-1]]
                end = vehicles[props["vehicle"]].get("end")
                last = end if end is not None else last_target["position"]
                assert math.dist(line[-1], last) < 1e-6
                eta = props["eta"]
                assert len(eta) == len(line)
                # Compass degrees clockwise from north, beside radians from east.
                assert len(props["heading_deg"]) == len(props["heading"])
                for rad, deg in zip(props["heading"], props["heading_deg"], strict=True):
                    assert (rad is None) == (deg is None)
                    if deg is not None:
                        assert 0 <= deg < 360
                        east, north = math.cos(rad), math.sin(rad)
                        assert math.sin(math.radians(deg)) == pytest.approx(east, abs=1e-6)
                        assert math.cos(math.radians(deg)) == pytest.approx(north, abs=1e-6)
                assert all(b >= a for a, b in itertools.pairwise(eta))
                # Without a recovery point the route ends with the last target's service.
                wait = 0.0 if end is not None else last_target.get("service_time", 0.0)
                assert math.isclose(eta[-1] + wait, props["travel_time"], rel_tol=1e-9)
                service = [targets[t].get("service_time", 0.0) for t in props["targets"]]
                assert [
                    d - a for a, d in zip(props["arrival"], props["departure"], strict=True)
                ] == pytest.approx(service)
            else:
                assert props["targets"] == []
    assert seen_vehicles == set(vehicles)
    assert seen_targets == set(targets)
    assert obstacles == len(scenario.get("obstacles") or [])
    total = sum(
        f["properties"]["travel_time"]
        for f in fc["features"]
        if f["properties"]["role"] in ("route", "idle_vehicle")
    )
    summary = fc["summary"]
    assert math.isclose(total, summary.get("total_time", summary["objective"]), rel_tol=1e-6)
    if "makespan" in summary:
        longest = max(
            f["properties"]["travel_time"]
            for f in fc["features"]
            if f["properties"]["role"] in ("route", "idle_vehicle")
        )
        assert math.isclose(longest, summary["makespan"], rel_tol=1e-6)
