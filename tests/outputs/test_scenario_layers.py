"""Obstacles and a dataset's land as GeoJSON polygons in the result's frame."""

from __future__ import annotations

import json

import numpy as np
import shapely.geometry
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers.geo import currents
from driftfleet.workers.outputs.scenario_layers import land_feature, obstacle_features

from tests.helpers.processes import ROOT
from tests.helpers.scenarios import small_scenario


def test_land_outlines_exactly_the_nodes_without_current() -> None:
    data = currents.read((ROOT / "examples" / "gulf_currents.nc").read_bytes())
    scenario = Scenario.model_validate(json.loads((ROOT / "examples" / "gulf.json").read_text()))
    feature = land_feature(scenario, data)
    assert feature is not None
    assert feature["properties"] == {"role": "obstacle", "kind": "land", "source": "dataset"}
    land = shapely.geometry.shape(feature["geometry"])
    assert land.is_valid and land.area > 0
    r = scenario.region
    assert land.bounds[0] >= r.x_min and land.bounds[2] <= r.x_max
    assert land.bounds[1] >= r.y_min and land.bounds[3] <= r.y_max
    lon, lat = np.meshgrid(data.lon, data.lat)
    inside = (lon > r.x_min) & (lon < r.x_max) & (lat > r.y_min) & (lat < r.y_max)
    dry = np.isnan(data.u)
    for x, y, is_land in zip(lon[inside], lat[inside], dry[inside], strict=True):
        assert land.contains(shapely.geometry.Point(x, y)) == bool(is_land), (x, y)
    for target in scenario.targets:
        assert not land.contains(shapely.geometry.Point(*target.position))


def test_obstacles_keep_the_scenario_frame_without_origin() -> None:
    features = obstacle_features(Scenario.model_validate(small_scenario()))
    assert len(features) == 1
    ring = features[0]["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and sorted(map(tuple, ring[:-1])) == [
        (400.0, 350.0),
        (400.0, 500.0),
        (420.0, 350.0),
        (420.0, 500.0),
    ]
    assert shapely.geometry.Polygon(ring).exterior.is_ccw
