"""Geographic frames: the local metric projection a geographic scenario is planned in.

A scenario with ``"crs": "EPSG:4326"`` gives positions, vertices and the region in WGS 84
longitude/latitude; a local scenario may place its (0, 0) on the Earth with ``"origin": [lon,
lat]``. Either way the planner works in metres in an **azimuthal equidistant** projection on
the WGS 84 ellipsoid (pyproj ``+proj=aeqd``) centred on the region's centre (or on the
origin): distances and bearings from the centre are exact, and the scale error elsewhere grows
as about d^2 / (6 R^2) with the distance d from the centre, 0.4 % at the largest region the
limits allow (every point within ``MAX_GEO_RADIUS_M`` of the centre). The contract states the
frame, so validation (cell counts in metres) and the workers use this one definition.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

MAX_GEO_RADIUS_M = 1_000_000.0
"""Every point of a geographic region lies within this distance of the projection's centre."""
MAX_ABS_LATITUDE = 85.0
"""Regions stay off the poles, where a longitude/latitude box stops being a useful region."""
EDGE_SAMPLES = 64
"""Points per region edge when projecting its outline (edges of a lon/lat box are curved)."""


@dataclass(frozen=True)
class Frame:
    """The aeqd projection centred at ``(lon0, lat0)``: lon/lat degrees <-> local metres."""

    lon0: float
    lat0: float

    @property
    def proj4(self) -> str:
        return f"+proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} +datum=WGS84 +units=m"

    def to_local(self, lonlat: np.ndarray) -> np.ndarray:
        """``(k, 2)`` [lon, lat] degrees to ``(k, 2)`` [x east, y north] metres."""
        p = np.asarray(lonlat, dtype=float).reshape(-1, 2)
        x, y = _transformers(self.proj4)[0].transform(p[:, 0], p[:, 1])
        return np.column_stack([x, y])

    def to_lonlat(self, xy: np.ndarray) -> np.ndarray:
        """``(k, 2)`` local metres to ``(k, 2)`` [lon, lat] degrees."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        lon, lat = _transformers(self.proj4)[1].transform(p[:, 0], p[:, 1])
        return np.column_stack([lon, lat])


@lru_cache(maxsize=64)
def _transformers(proj4: str) -> tuple[Any, Any]:
    # Building a Transformer costs milliseconds; a job converts thousands of points a few times.
    from pyproj import Transformer

    forward = Transformer.from_crs("EPSG:4326", proj4, always_xy=True)
    inverse = Transformer.from_crs(proj4, "EPSG:4326", always_xy=True)
    return forward, inverse


def region_outline(x_min: float, y_min: float, x_max: float, y_max: float) -> np.ndarray:
    """Points along the boundary of a lon/lat box, ``(4 * EDGE_SAMPLES, 2)``."""
    t = np.linspace(0.0, 1.0, EDGE_SAMPLES, endpoint=False)
    south = np.column_stack([x_min + t * (x_max - x_min), np.full_like(t, y_min)])
    east = np.column_stack([np.full_like(t, x_max), y_min + t * (y_max - y_min)])
    north = np.column_stack([x_max - t * (x_max - x_min), np.full_like(t, y_max)])
    west = np.column_stack([np.full_like(t, x_min), y_max - t * (y_max - y_min)])
    return np.vstack([south, east, north, west])


def geographic_frame(x_min: float, y_min: float, x_max: float, y_max: float) -> Frame:
    """The frame of an EPSG:4326 region: centred on the box's centre."""
    return Frame(0.5 * (x_min + x_max), 0.5 * (y_min + y_max))


def local_bounds(
    frame: Frame, x_min: float, y_min: float, x_max: float, y_max: float
) -> tuple[float, float, float, float]:
    """The local bounding box ``(x_min, y_min, x_max, y_max)`` (metres) of a lon/lat box."""
    xy = frame.to_local(region_outline(x_min, y_min, x_max, y_max))
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
