"""Geographic scenarios end to end in-process: routes checked against an independent
simulation through the dataset, land, obstacles with holes, and the GPX / QGC exports."""

from __future__ import annotations

import copy
import itertools
import json
from functools import cache
from typing import Any

import gpxpy
import numpy as np
import pytest
from driftfleet.workers.outputs import exports
from driftfleet.workers.pipeline import Context
from driftfleet.workers.runtime.jobs import execute
from pyproj import Geod
from scipy.interpolate import RegularGridInterpolator

from tests.geo.helpers import cmems_bytes, example, scenario_with, store_with
from tests.geojson_check import assert_valid_result

GEOD = Geod(ellps="WGS84")


@cache
def solved() -> tuple[dict[str, Any], dict[str, Any]]:
    store, (dataset_id,) = store_with(cmems_bytes())
    scenario = scenario_with(dataset_id)
    outcome = execute(
        {"scenario": scenario, "algorithm": "dtaa", "seed": 0}, Context(datasets=store)
    )
    assert "result" in outcome, outcome
    return scenario, outcome["result"]


def routes(fc: dict[str, Any]) -> list[dict[str, Any]]:
    return [f for f in fc["features"] if f["properties"]["role"] == "route"]


class IndependentCurrents:
    """The dataset's first slice interpolated bilinearly in lon/lat by scipy, land (NaN)
    nodes dropping out with renormalised weights (the rule of docs/scenario.md)."""

    def __init__(self) -> None:
        ds = example().cmems_dataset()
        lat = ds["latitude"].values.astype(float)
        lon = ds["longitude"].values.astype(float)
        u = ds["uo"].values[0, 0].astype(float)
        v = ds["vo"].values[0, 0].astype(float)
        valid = np.isfinite(u) & np.isfinite(v)
        make = lambda a: RegularGridInterpolator((lat, lon), a, method="linear")  # noqa: E731
        self.u, self.v = make(np.where(valid, u, 0.0)), make(np.where(valid, v, 0.0))
        self.w = make(valid.astype(float))

    def __call__(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        p = np.column_stack([lat, lon])
        w = self.w(p)
        return np.column_stack([self.u(p) / w, self.v(p) / w])


def simulate(
    coords: list[list[float]], speed: float, field: IndependentCurrents, step_m: float = 100.0
) -> float:
    """Travel time along a lon/lat polyline, each edge a geodesic crossed in sub-steps of
    ``step_m`` metres: steering so the ground track follows the geodesic, the ground speed is
    w.d + sqrt(s^2 - (w x d)^2) with the current w at the sub-step's midpoint."""
    total = 0.0
    for (lon0, lat0), (lon1, lat1) in itertools.pairwise(coords):
        az, _, length = GEOD.inv(lon0, lat0, lon1, lat1)
        n = max(1, int(np.ceil(length / step_m)))
        mid_lon, mid_lat, mid_az = GEOD.fwd(
            np.full(n, lon0), np.full(n, lat0), np.full(n, az), (np.arange(n) + 0.5) * length / n
        )
        # The geodesic's direction at the midpoint: its forward azimuth there.
        back = np.radians(mid_az + 180.0)
        d = np.column_stack([np.sin(back), np.cos(back)])
        w = field(mid_lon, mid_lat)
        along = np.sum(w * d, axis=1)
        cross = w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]
        ground = along + np.sqrt(speed**2 - cross**2)
        assert np.all(ground > 0)
        total += float(np.sum(length / n / ground))
    return total


def test_result_is_wgs84_geojson_with_crs() -> None:
    scenario, fc = solved()
    assert fc["summary"]["crs"] == "EPSG:4326"
    assert_valid_result(fc, scenario)
    for feature in routes(fc):
        coords = np.asarray(feature["geometry"]["coordinates"])
        assert np.all((coords[:, 0] > 4.0 - 0.01) & (coords[:, 0] < 4.6 + 0.01))
        assert np.all((coords[:, 1] > 43.0 - 0.01) & (coords[:, 1] < 43.36 + 0.01))


def test_route_times_agree_with_an_independent_simulation() -> None:
    _, fc = solved()
    field = IndependentCurrents()
    checked = 0
    for feature in routes(fc):
        p = feature["properties"]
        simulated = simulate(feature["geometry"]["coordinates"], p["speed"], field)
        assert simulated == pytest.approx(p["travel_time"], rel=0.03), p["vehicle"]
        checked += 1
    assert checked >= 2


def test_route_lengths_match_geodesics() -> None:
    scenario, fc = solved()
    from driftfleet.schemas.scenario import Scenario

    frame = Scenario.model_validate(scenario).frame
    assert frame is not None
    for feature in routes(fc):
        coords = np.asarray(feature["geometry"]["coordinates"])
        local = frame.to_local(coords)
        planar = float(np.sum(np.hypot(*np.diff(local, axis=0).T)))
        geodesic = GEOD.line_length(coords[:, 0], coords[:, 1])
        assert planar == pytest.approx(geodesic, rel=0.0042)


def test_no_route_vertex_or_segment_on_land() -> None:
    _, fc = solved()
    land = IndependentCurrents()
    for feature in routes(fc):
        coords = np.asarray(feature["geometry"]["coordinates"])
        # Every vertex, and points every ~50 m along every segment, have water nearby.
        for a, b in itertools.pairwise(coords):
            _, _, length = GEOD.inv(*a, *b)
            t = np.linspace(0, 1, max(2, int(length / 50)))[:, None]
            pts = a + t * (b - a)
            assert np.all(land.w(np.column_stack([pts[:, 1], pts[:, 0]])) > 0)
        ds = example()
        lon, lat = coords[:, 0], coords[:, 1]
        assert np.all(lat < ds.coast(lon)), "north of the coast is land"


def test_target_on_land_is_named() -> None:
    store, (dataset_id,) = store_with(cmems_bytes())
    scenario = scenario_with(dataset_id)
    scenario["targets"][3]["position"] = [4.30, 43.10]  # the island
    outcome = execute({"scenario": scenario}, Context(datasets=store))
    error = outcome["error"]
    assert error["path"] == ["scenario", "targets", 3, "position"]
    assert "'T4'" in error["message"] and "on land" in error["message"]
    scenario = scenario_with(dataset_id)
    scenario["vehicles"][0]["position"] = [4.10, 43.40]  # north of the coast
    error = execute({"scenario": scenario}, Context(datasets=store))["error"]
    assert error["path"] == ["scenario", "vehicles", 0, "position"]
    assert "'ASV1'" in error["message"]


def test_geojson_obstacle_with_a_hole() -> None:
    ring = [[0, 0], [1000, 0], [1000, 1000], [0, 1000], [0, 0]]
    hole = [[300, 300], [700, 300], [700, 700], [300, 700], [300, 300]]
    scenario = {
        "region": {"x_min": -500, "y_min": -500, "x_max": 1500, "y_max": 1500},
        "grid": {"cell_size": 50},
        "field": {"kind": "uniform", "velocity": [0.0, 0.0]},
        "obstacles": [
            {"kind": "geojson", "geometry": {"type": "Polygon", "coordinates": [ring, hole]}}
        ],
        "targets": [{"id": "T1", "position": [1400, 500], "demands": ["A"]}],
        "vehicles": [{"id": "V1", "position": [-400, 500], "capability": "A"}],
    }
    fc = execute({"scenario": scenario}, Context())["result"]
    coords = np.asarray(routes(fc)[0]["geometry"]["coordinates"])
    # Around the square, not through it: the route leaves y in [0, 1000] to pass.
    assert coords[:, 1].max() > 1000 or coords[:, 1].min() < 0
    assert fc["summary"]["crs"] == "local"
    inside_hole = copy.deepcopy(scenario)
    inside_hole["targets"][0]["position"] = [500, 500]
    assert execute({"scenario": inside_hole}, Context())["error"]["code"] == "unreachable"
    on_ring = copy.deepcopy(scenario)
    on_ring["targets"][0]["position"] = [100, 500]
    error = execute({"scenario": on_ring}, Context())["error"]
    assert error["path"] == ["scenario", "targets", 0, "position"]
    assert "inside an obstacle" in error["message"]


def test_local_frame_with_origin_answers_wgs84() -> None:
    scenario = {
        "origin": [4.3, 43.2],
        "region": {"x_min": 0, "y_min": 0, "x_max": 2000, "y_max": 2000},
        "grid": {"cell_size": 100},
        "field": {"kind": "uniform", "velocity": [0.0, 0.0]},
        "targets": [{"id": "T1", "position": [1500, 1500], "demands": ["A"]}],
        "vehicles": [{"id": "V1", "position": [100, 100], "capability": "A"}],
    }
    fc = execute({"scenario": scenario}, Context())["result"]
    assert fc["summary"]["crs"] == "EPSG:4326"
    route = routes(fc)[0]["geometry"]["coordinates"]
    target = next(f for f in fc["features"] if f["properties"]["role"] == "target")
    _, _, d = GEOD.inv(4.3, 43.2, *target["geometry"]["coordinates"])
    assert d == pytest.approx(np.hypot(1500, 1500), abs=0.01)
    assert route[-1] == pytest.approx(target["geometry"]["coordinates"], abs=1e-8)


def test_gpx_parses_and_matches_the_routes() -> None:
    _, fc = solved()
    doc = gpxpy.parse(exports.gpx(fc))
    assert doc.version == "1.1"
    by_name = {r.name: r for r in doc.routes}
    assert set(by_name) == set(exports.routed_vehicles(fc))
    for feature in routes(fc):
        p = feature["properties"]
        points = by_name[p["vehicle"]].points
        coords = feature["geometry"]["coordinates"]
        np.testing.assert_allclose(
            [[pt.longitude, pt.latitude] for pt in points], coords, atol=1e-9
        )
        named = [pt.name for pt in points if not pt.name.startswith(p["vehicle"] + "-")]
        assert named == p["targets"]
        targets = {
            f["id"]: f["geometry"]["coordinates"]
            for f in fc["features"]
            if f["properties"]["role"] == "target"
        }
        for pt in points:
            if pt.name in targets:
                assert [pt.longitude, pt.latitude] == pytest.approx(targets[pt.name], abs=1e-7)


def test_qgc_plans_match_the_routes_lat_lon_order_included() -> None:
    _, fc = solved()
    for feature in routes(fc):
        p = feature["properties"]
        plan = json.loads(json.dumps(exports.qgc_plan(fc, p["vehicle"])))
        coords = feature["geometry"]["coordinates"]
        mission = plan["mission"]
        assert plan["fileType"] == "Plan" and mission["cruiseSpeed"] == p["speed"]
        assert mission["plannedHomePosition"][:2] == [coords[0][1], coords[0][0]]
        items = mission["items"]
        assert len(items) == len(coords) - 1
        for item, (lon, lat) in zip(items, coords[1:], strict=True):
            assert item["command"] == 16 and item["frame"] == 3
            assert item["params"][4] == lat and item["params"][5] == lon
        assert 43.0 <= items[0]["params"][4] <= 43.4 and 4.0 <= items[0]["params"][5] <= 4.6


def test_exports_refuse_local_results() -> None:
    from tests.conftest import small_scenario

    fc = execute({"scenario": small_scenario()}, Context())["result"]
    with pytest.raises(exports.ExportError, match="local metres"):
        exports.gpx(fc)
    with pytest.raises(exports.ExportError, match="local metres"):
        exports.qgc_plan(fc, "V1")


def test_driftfleet_solve_with_currents_matches_the_job_path() -> None:
    import driftfleet

    _, fc = solved()
    again = driftfleet.solve(example().SCENARIO, currents=cmems_bytes())
    assert again.summary.crs == "EPSG:4326"
    assert again.summary.routes == fc["summary"]["routes"]
    assert again.summary.objective == pytest.approx(fc["summary"]["objective"])


def test_curvilinear_grids_are_refused_not_misread() -> None:
    from driftfleet.workers.geo import currents

    from tests.geo.helpers import to_bytes

    ds = example().cmems_dataset().rename({"latitude": "y", "longitude": "x"})
    ds = ds.drop_vars(["x", "y"])  # dims left without 1-D coordinates, as NEMO's (y, x)
    with pytest.raises(currents.DatasetError, match="curvilinear"):
        currents.info(to_bytes(ds), "x")


def test_headings_are_from_true_east_and_solve_eq_1() -> None:
    """Each segment's heading against eq. (1) solved independently where the segment starts
    (geodesic azimuth, scipy currents): equal on most segments."""
    _, fc = solved()
    field = IndependentCurrents()
    diffs = []
    for feature in routes(fc):
        c = np.asarray(feature["geometry"]["coordinates"])
        p = feature["properties"]
        for k in range(len(c) - 1):
            # The heading holds where the segment starts (any-angle segments are long and the
            # current changes along them; the vehicle re-steers as it goes).
            az, _, _ = GEOD.inv(*c[k], *c[k + 1])
            start_az = np.radians(az)
            d = np.array([np.sin(start_az), np.cos(start_az)])
            w = field(np.array([c[k][0]]), np.array([c[k][1]]))[0]
            cross = w[0] * d[1] - w[1] * d[0]
            water = (w @ d + np.sqrt(p["speed"] ** 2 - cross**2)) * d - w
            psi = np.arctan2(water[1], water[0])
            diffs.append(abs((p["heading"][k] - psi + np.pi) % (2 * np.pi) - np.pi))
    assert np.median(np.degrees(diffs)) < 0.5
