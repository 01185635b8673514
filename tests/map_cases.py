"""Scenarios and results for the map tests: a solved local one and a geographic one.

Until geographic frames land in the planner, the geographic case is built by hand: the local
scenario's result with every coordinate mapped to lon/lat near 54.3 N 10.1 E (Kiel Bay, where
a degree of longitude is 0.58 of a degree of latitude, so a wrong aspect would show) and
``summary.crs = "EPSG:4326"``, as a geographic job's result looks.
"""

from __future__ import annotations

import copy
import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Any

from tests.conftest import small_scenario

ROOT = Path(__file__).resolve().parents[1]
GULF = ROOT / "examples" / "gulf.json"
GULF_CURRENTS = ROOT / "examples" / "gulf_currents.nc"
DATASET_CELL_M = 1500
"""A coarser grid than the example's 500 m: the same mission planned in ~3 s."""

LON0, LAT0 = 10.1, 54.3
M_PER_DEG_LAT = 111_320.0


def to_lonlat(p: list[float]) -> list[float]:
    """Local metres -> lon/lat degrees on a tangent plane at (LON0, LAT0)."""
    return [
        LON0 + p[0] / (M_PER_DEG_LAT * math.cos(math.radians(LAT0))),
        LAT0 + p[1] / M_PER_DEG_LAT,
    ]


def local_case(algorithm: str = "dtaa") -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario, result) of the small scenario solved in-process."""
    import driftfleet

    scenario = small_scenario()
    return scenario, driftfleet.solve(scenario, algorithm=algorithm).model_dump(mode="json")


def geographic_case() -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario, result) of the local case moved to lon/lat, with a uniform current and a
    GeoJSON obstacle with a hole."""
    scenario, result = local_case()
    geo = copy.deepcopy(scenario)
    geo["crs"] = "EPSG:4326"
    (x0, y0), (x1, y1) = to_lonlat([0, 0]), to_lonlat([1000, 1000])
    geo["region"] = {"x_min": x0, "y_min": y0, "x_max": x1, "y_max": y1}
    geo["field"] = {"kind": "uniform", "velocity": [0.2, -0.1]}
    outer = [to_lonlat(p) for p in ([380, 330], [440, 330], [440, 520], [380, 520], [380, 330])]
    hole = [to_lonlat(p) for p in ([400, 350], [420, 350], [420, 500], [400, 500], [400, 350])]
    geo["obstacles"] = [
        {"kind": "geojson", "geometry": {"type": "Polygon", "coordinates": [outer, hole]}}
    ]
    for t in geo["targets"]:
        t["position"] = to_lonlat(t["position"])
    for v in geo["vehicles"]:
        v["position"] = to_lonlat(v["position"])
    moved = copy.deepcopy(result)
    # The local obstacle features stand for the local rectangle, not the polygon above.
    moved["features"] = [f for f in moved["features"] if f["properties"]["role"] != "obstacle"]
    for feature in moved["features"]:
        g = feature["geometry"]
        g["coordinates"] = (
            [to_lonlat(c) for c in g["coordinates"]]
            if g["type"] == "LineString"
            else to_lonlat(g["coordinates"])
        )
    moved["summary"]["crs"] = "EPSG:4326"
    return geo, moved


def dataset_scenario() -> dict[str, Any]:
    """The geographic example (examples/gulf.json: lon/lat, a GeoJSON island obstacle) on a
    coarser grid; its field names the example's dataset, examples/gulf_currents.nc."""
    from driftfleet.workers.geo import datasets

    scenario = json.loads(GULF.read_text())
    scenario["grid"]["cell_size"] = DATASET_CELL_M
    scenario, _ = datasets.with_currents(scenario, GULF_CURRENTS.read_bytes())
    return scenario


@lru_cache(maxsize=1)
def _dataset_solved() -> tuple[str, str]:
    import driftfleet

    scenario = dataset_scenario()
    result = driftfleet.solve(scenario, currents=GULF_CURRENTS).model_dump(mode="json")
    return json.dumps(scenario), json.dumps(result)


def dataset_case() -> tuple[dict[str, Any], dict[str, Any], Any]:
    """(scenario, result, dataset store) of a dataset mission with land, solved in-process
    once per test session."""
    from driftfleet.workers.geo import datasets

    scenario, result = (json.loads(x) for x in _dataset_solved())
    _, store = datasets.with_currents(scenario, GULF_CURRENTS.read_bytes())
    return scenario, result, store


TIDE = {"kind": "uniform", "times": [0, 300, 600], "velocity": [[0.3, 0], [0, 0], [-0.3, 0]]}
"""A tide on the small scenario's 1 km square: east, slack at 300 s, west from 600 s on (held
after), so a mission of about 24 min sees it turn."""


def tide_scenario(**overrides: Any) -> dict[str, Any]:
    """The small scenario in `TIDE` on a coarse grid (100 m cells: planned in about 0.5 s)."""
    scenario = small_scenario(field=copy.deepcopy(TIDE), **overrides)
    scenario["grid"]["cell_size"] = 100
    return scenario


@lru_cache(maxsize=1)
def _tide_solved() -> str:
    import driftfleet

    return json.dumps(driftfleet.solve(tide_scenario()).model_dump(mode="json"))


def tide_case() -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario, result) of `tide_scenario`, solved in-process once per test session."""
    return tide_scenario(), json.loads(_tide_solved())
