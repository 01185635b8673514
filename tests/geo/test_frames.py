"""The local projection: round trips, and lengths in metres against geodesics."""

from __future__ import annotations

import numpy as np
import pytest
from driftfleet.schemas import frames
from driftfleet.schemas.scenario import Scenario
from pyproj import Geod

GEOD = Geod(ellps="WGS84")
STATED_DISTORTION = 0.0042
"""docs/scenario.md: aeqd's scale error is at most 0.42 % within MAX_GEO_RADIUS_M of the centre."""


@pytest.mark.parametrize("lat0", [0.0, 43.2, 60.0, -70.0])
def test_round_trip_lonlat_local_lonlat(lat0: float) -> None:
    frame = frames.Frame(4.3, lat0)
    rng = np.random.default_rng(1)
    # Points up to ~1000 km away in every direction (what the limits allow).
    az = rng.uniform(-180, 180, 500)
    dist = rng.uniform(0, frames.MAX_GEO_RADIUS_M, 500)
    lon, lat, _ = GEOD.fwd(np.full(500, 4.3), np.full(500, lat0), az, dist)
    lonlat = np.column_stack([lon, lat])
    back = frame.to_lonlat(frame.to_local(lonlat))
    np.testing.assert_allclose(back, lonlat, atol=1e-9)
    # Equidistant: the distance from the centre is the geodesic distance, to the millimetre.
    np.testing.assert_allclose(np.hypot(*frame.to_local(lonlat).T), dist, atol=1e-3)


def test_lengths_match_geodesics_within_the_stated_distortion() -> None:
    frame = frames.Frame(-30.0, 60.0)
    rng = np.random.default_rng(2)
    lon0, lat0, _ = GEOD.fwd(
        np.full(400, -30.0),
        np.full(400, 60.0),
        rng.uniform(-180, 180, 400),
        rng.uniform(0, frames.MAX_GEO_RADIUS_M - 20_000, 400),
    )
    lon1, lat1, _ = GEOD.fwd(lon0, lat0, rng.uniform(-180, 180, 400), np.full(400, 10_000.0))
    a = frame.to_local(np.column_stack([lon0, lat0]))
    b = frame.to_local(np.column_stack([lon1, lat1]))
    ratio = np.hypot(*(b - a).T) / 10_000.0
    assert ratio.min() > 1 - 1e-4
    assert ratio.max() < 1 + STATED_DISTORTION
    assert ratio.max() > 1 + 0.003, "the far edge of the largest region does show distortion"


def test_region_limit_and_frame_rules() -> None:
    base = {
        "crs": "EPSG:4326",
        "grid": {"cell_size": 5000},
        "field": {"kind": "uniform", "velocity": [0, 0]},
        "targets": [{"id": "T", "position": [1, 1], "demands": ["A"]}],
        "vehicles": [{"id": "V", "position": [0.5, 0.5], "capability": "A"}],
    }
    ok = Scenario.model_validate(
        {**base, "region": {"x_min": 0, "y_min": 0, "x_max": 2, "y_max": 2}}
    )
    assert ok.frame == frames.Frame(1.0, 1.0)
    with pytest.raises(ValueError, match=r"region_too_large|within 1000 km"):
        Scenario.model_validate(
            {**base, "region": {"x_min": -20, "y_min": -20, "x_max": 20, "y_max": 20}}
        )
    with pytest.raises(ValueError, match="longitude"):
        Scenario.model_validate(
            {**base, "region": {"x_min": 0, "y_min": 0, "x_max": 200, "y_max": 2}}
        )
    with pytest.raises(ValueError, match="local metres"):
        Scenario.model_validate(
            {
                **base,
                "region": {"x_min": 0, "y_min": 0, "x_max": 2, "y_max": 2},
                "field": {"kind": "linear", "gradient": [[0, 0], [0, 0]]},
            }
        )
