"""The map's layers (workers.map_layers): what both the HTML map and the PNG draw."""

from __future__ import annotations

import math

import numpy as np
import pytest
from driftfleet.workers.outputs.map_layers import PALETTE, map_layers, tangent_plane

from tests.conftest import matrix_scenario
from tests.map_cases import LAT0, LON0, geographic_case, local_case, to_lonlat


def test_local_layers_carry_every_route_target_and_figure() -> None:
    scenario, result = local_case()
    layers = map_layers(scenario, result)
    assert layers["crs"] == "local" and layers["axes"] == ["x east (m)", "y north (m)"]
    assert layers["aspect"] == 1.0
    assert [r["vehicle"] for r in layers["routes"]] == [v["id"] for v in scenario["vehicles"]]
    assert [r["colour"] for r in layers["routes"]] == list(PALETTE[:3])
    assert {t["id"] for t in layers["targets"]} == {t["id"] for t in scenario["targets"]}
    assert layers["legend"]["q"] == result["summary"]["q"]
    assert layers["legend"]["objective"] == result["summary"]["objective"]
    # The extent holds the whole region and a margin.
    x0, y0, x1, y1 = layers["extent"]
    assert x0 < 0 and y0 < 0 and x1 > 1000 and y1 > 1000
    assert layers["obstacles"] == [[[[400, 350], [420, 350], [420, 500], [400, 500]]]]


def test_stops_are_the_route_targets_with_cumulative_etas() -> None:
    scenario, result = local_case()
    layers = map_layers(scenario, result)
    routed = [r for r in layers["routes"] if r["stops"]]
    assert routed, "the small scenario routes at least one vehicle"
    for r in routed:
        assert [s["target"] for s in r["stops"]] == result["summary"]["routes"][r["vehicle"]]
        etas = [s["eta"] for s in r["stops"]]
        assert etas == sorted(etas) and etas[0] > 0
        assert etas[-1] == pytest.approx(r["travel_time"])


def test_field_lattice_samples_the_paper_field() -> None:
    scenario, result = local_case()
    field = map_layers(scenario, result)["field"]
    points = np.asarray(field["points"])
    assert len(points) == 21 * 21
    # v_c = gradient @ [x, y]: check one node against the formula.
    (a, b), (c, d) = scenario["field"]["gradient"]
    x, y = points[100]
    assert field["u"][100] == pytest.approx(a * x + b * y, abs=1e-6)
    assert field["v"][100] == pytest.approx(c * x + d * y, abs=1e-6)
    speeds = np.hypot(field["u"], field["v"])
    assert field["speed_max"] == pytest.approx(speeds.max())


def test_geographic_layers_are_lon_lat_with_the_latitude_aspect() -> None:
    scenario, result = geographic_case()
    layers = map_layers(scenario, result)
    assert layers["crs"] == "EPSG:4326"
    assert layers["axes"][0].startswith("longitude") and layers["axes"][1].startswith("latitude")
    assert layers["aspect"] == pytest.approx(1 / math.cos(math.radians(LAT0)), rel=1e-3)
    x0, y0, x1, y1 = layers["extent"]
    assert 10.0 < x0 < x1 < 10.2 and 54.2 < y0 < y1 < 54.4
    # A uniform current is drawn; the GeoJSON obstacle keeps its hole.
    assert layers["field"]["u"][0] == pytest.approx(0.2)
    assert len(layers["obstacles"]) == 1 and len(layers["obstacles"][0]) == 2


def test_geographic_linear_field_is_sampled_in_the_planners_metres() -> None:
    # A linear field of a lon/lat scenario is defined in the planner's projected metres: the
    # map samples it there and turns each vector back to true east/north.
    from driftfleet.schemas.scenario import Region, frame_of

    scenario, result = geographic_case()
    scenario["field"] = {"kind": "linear", "gradient": [[3e-4, 0], [0, 3e-4]]}
    field = map_layers(scenario, result)["field"]
    assert field is not None
    frame = frame_of("EPSG:4326", None, Region(**scenario["region"]))
    assert frame is not None
    xy = frame.to_local(np.asarray(field["points"]))
    uv = np.column_stack([field["u"], field["v"]])
    # A radial field: |v| = 3e-4 |x|, and outward (the rotation is under a degree here).
    assert np.hypot(uv[:, 0], uv[:, 1]) == pytest.approx(
        3e-4 * np.hypot(xy[:, 0], xy[:, 1]), rel=2e-3
    )
    cosine = (uv * xy).sum(axis=1) / np.hypot(*uv.T) / np.hypot(*xy.T)
    assert cosine.min() > math.cos(math.radians(1))


def test_dataset_mission_has_its_currents_land_and_etas() -> None:
    from tests.map_cases import dataset_case

    scenario, result, store = dataset_case()
    layers = map_layers(scenario, result, store)
    field = layers["field"]
    assert field is not None and len(field["points"]) > 100
    # The example's coastal jet reaches 0.7 m/s westward: the lattice sees it.
    assert 0.5 < field["speed_max"] < 0.75 and min(field["u"]) < -0.5
    # Land: the coast north of ~43.3 N and the island at 4.30 E 43.10 N, from the dataset.
    assert layers["land_is"] == "obstacle" and len(layers["land"]) >= 2
    import shapely

    land = shapely.union_all([shapely.Polygon(p[0], p[1:]) for p in layers["land"]])
    assert land.contains(shapely.Point(4.30, 43.10)) and land.contains(shapely.Point(4.3, 43.36))
    assert not land.contains(shapely.Point(4.3, 43.2))
    # No arrow sits on land.
    assert not any(land.contains(shapely.Point(p)) for p in field["points"])
    routed = [r for r in layers["routes"] if r["stops"]]
    assert routed and all(len(r["etas"]) == len(r["coordinates"]) for r in routed)
    # A dataset no longer stored (expired): the map leaves the field and land out.
    scenario["field"]["id"] = "f" * 64
    bare = map_layers(scenario, result, store)
    assert bare["field"] is None and bare["land"] == [] and bare["routes"] == layers["routes"]


def test_skipped_targets_are_marked_from_the_summary() -> None:
    scenario, result = local_case()
    result["summary"]["skipped"] = ["T2"]
    result["features"] = [f for f in result["features"] if f["properties"].get("target") != "T2"]
    layers = map_layers(scenario, result)
    marked = {t["id"]: t["skipped"] for t in layers["targets"]}
    assert marked["T2"] is True and not any(v for k, v in marked.items() if k != "T2")
    t2 = next(t for t in scenario["targets"] if t["id"] == "T2")
    assert next(t for t in layers["targets"] if t["id"] == "T2")["position"] == t2["position"]
    assert layers["skipped"] == ["T2"]


def test_cost_matrix_scenario_has_no_field_and_fits_its_points() -> None:
    import driftfleet

    scenario = matrix_scenario()
    result = driftfleet.solve(scenario, algorithm="exact").model_dump(mode="json")
    layers = map_layers(scenario, result)
    assert layers["field"] is None and layers["obstacles"] == []
    x0, y0, x1, y1 = layers["extent"]
    # Positions span 0..10 m: the default 1 km region is not part of the picture.
    assert -1.5 <= x0 < 0 and 10 < x1 <= 11.5 and -1.5 <= y0 < 0 and 10 < y1 <= 11.5


def test_tangent_plane_matches_the_textbook_degree_lengths() -> None:
    # At 45 N a degree of latitude is 111,132 m and one of longitude 78,847 m (WGS 84).
    lon, lat = tangent_plane([0.0, 45.0])(np.array([[78_847.0, 111_132.0]]))[0]
    assert lon == pytest.approx(1.0, abs=2e-5) and lat - 45.0 == pytest.approx(1.0, abs=2e-5)


def test_local_scenario_with_origin_is_moved_onto_its_geographic_result() -> None:
    local, _ = local_case()
    _, geo_result = geographic_case()
    local["origin"] = [LON0, LAT0]
    layers = map_layers(local, geo_result)
    assert layers["crs"] == "EPSG:4326"
    # The obstacle [400, 420] x [350, 500] m lands where the result's frame puts it.
    ring = np.asarray(layers["obstacles"][0][0])
    expected = np.asarray([to_lonlat(p) for p in ([400, 350], [420, 350], [420, 500], [400, 500])])
    assert np.abs(ring - expected).max() < 3e-5  # degrees: within 3 m
    field = layers["field"]
    assert field is not None and 10.0 < field["points"][0][0] < 10.2
    assert field["spacing"][0] == pytest.approx(field["spacing"][1] * layers["aspect"], rel=0.01)
    # Without an origin a local frame cannot be placed on lon/lat axes: nothing misdrawn.
    del local["origin"]
    bare = map_layers(local, geo_result)
    assert bare["obstacles"] == [] and bare["field"] is None


def test_local_scenario_with_origin_draws_its_dataset_on_the_earth() -> None:
    # The same mission in a local frame placed by "origin": the lattice is in metres, the map
    # in lon/lat, and the dataset is sampled where each lattice point lands on the Earth.
    import shapely
    from driftfleet.schemas.frames import Frame

    from tests.map_cases import dataset_case

    scenario, result, store = dataset_case()
    origin = (4.3, 43.18)
    frame = Frame(*origin)
    r = scenario["region"]
    (x0, y0), (x1, y1) = frame.to_local(
        np.array([[r["x_min"], r["y_min"]], [r["x_max"], r["y_max"]]])
    )
    local = {
        **scenario,
        "crs": "local",
        "origin": list(origin),
        "region": {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1},
        "obstacles": [],
    }
    layers = map_layers(local, result, store)
    assert layers["crs"] == "EPSG:4326"
    field = layers["field"]
    assert field is not None and 4.0 < field["points"][0][0] < 4.1 and min(field["u"]) < -0.5
    land = shapely.union_all([shapely.Polygon(p[0], p[1:]) for p in layers["land"]])
    assert land.contains(shapely.Point(4.30, 43.10)) and not land.contains(shapely.Point(4.3, 43.2))
