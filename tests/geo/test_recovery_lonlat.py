"""Recovery points in lon/lat missions: every algorithm's routes finish at their vehicle's
``end`` (a dataset field, a uniform field and a caller-given matrix), and the GPX, QGC and map
outputs of such results take them."""

from __future__ import annotations

import copy
import json
from typing import Any

import gpxpy
import numpy as np
import pytest
from driftfleet.workers.errors import MissionError
from driftfleet.workers.outputs import exports
from driftfleet.workers.outputs.map_layers import map_layers

import driftfleet
from tests.helpers.processes import ROOT

ENDS = {"ASV1": [4.02, 43.02], "AUV1": [4.58, 43.25]}  # water: another vehicle's start
ALGORITHMS = ("dtaa", "greedy", "hgs", "exact")
OPTIONS: dict[str, dict[str, Any]] = {"hgs": {"max_iterations": 200}}


def gulf(field: str) -> tuple[dict[str, Any], Any]:
    """The lon/lat example with recovery points, on its dataset, a uniform current or given
    times (a great-circle-free stand-in: the planner's times of the uniform variant)."""
    scenario = json.loads((ROOT / "examples" / "gulf.json").read_text())
    for v in scenario["vehicles"]:
        if v["id"] in ENDS:
            v["end"] = ENDS[v["id"]]
    if field == "dataset":
        return scenario, ROOT / "examples" / "gulf_currents.nc"
    scenario["field"] = {"kind": "uniform", "velocity": [0.1, -0.05]}
    scenario["obstacles"] = []
    if field == "uniform":
        return scenario, None
    nodes = [t["id"] for t in scenario["targets"]] + [v["id"] for v in scenario["vehicles"]]
    ends = [f"{v}:end" for v in ENDS]
    points = [t["position"] for t in scenario["targets"]] + [
        v["position"] for v in scenario["vehicles"]
    ]
    points += list(ENDS.values())
    lonlat = np.array(points)
    # Metres between lon/lat points near 43 N, at 1.5 m/s: a plausible matrix, not a plan.
    scale = np.array([111_320 * np.cos(np.radians(43.1)), 110_540])
    d = np.linalg.norm((lonlat[:, None, :] - lonlat[None, :, :]) * scale, axis=-1) / 1.5
    given = copy.deepcopy(scenario)
    for key in ("field", "grid", "obstacles"):
        given.pop(key, None)
    given["cost_matrix"] = {"nodes": nodes + ends, "times": d.round(3).tolist()}
    return given, None


def finish(collection: dict[str, Any], vehicle: str) -> list[float]:
    (feature,) = [
        f
        for f in collection["features"]
        if f["properties"].get("role") == "route" and f["properties"]["vehicle"] == vehicle
    ]
    return list(feature["geometry"]["coordinates"][-1])


@pytest.mark.parametrize("field", ["dataset", "uniform", "given"])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_routes_finish_at_their_lonlat_recovery_point(field: str, algorithm: str) -> None:
    scenario, currents = gulf(field)
    fc = driftfleet.solve(
        scenario, algorithm, seed=1, options=OPTIONS.get(algorithm), currents=currents
    )
    collection = fc.model_dump(mode="json")
    routed = exports.routed_vehicles(collection)
    assert set(ENDS) & set(routed), routed  # the case exercises at least one end
    for vehicle, end in ENDS.items():
        if vehicle in routed:
            np.testing.assert_allclose(finish(collection, vehicle), end, atol=1e-6)
    # The outputs take such a route: GPX ends there, QGC and the map are drawn.
    parsed = gpxpy.parse(exports.gpx(collection))
    last = {r.name: r.points[-1] for r in parsed.routes}
    for vehicle, end in ENDS.items():
        if vehicle in routed:
            point = last[vehicle]
            np.testing.assert_allclose([point.longitude, point.latitude], end, atol=1e-6)
    for vehicle in routed:
        plan = exports.qgc_plan(collection, vehicle)
        assert plan["fileType"] == "Plan" and plan["mission"]["items"]
    layers = map_layers(scenario, collection)
    drawn = {r["vehicle"]: r["coordinates"][-1] for r in layers["routes"]}
    for vehicle, end in ENDS.items():
        if vehicle in routed:
            np.testing.assert_allclose(drawn[vehicle], end, atol=1e-6)


def test_ga_refuses_recovery_points_by_name() -> None:
    scenario, currents = gulf("uniform")
    with pytest.raises(MissionError) as got:
        driftfleet.solve(scenario, "ga", currents=currents)
    assert "ga" in got.value.message
