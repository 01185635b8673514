"""Write the geographic example: a CMEMS-style NetCDF of currents and a scenario that uses it.

    python examples/make_geo_example.py            # writes examples/gulf_currents.nc
                                                   # and examples/gulf.json
    driftfleet solve examples/gulf.json --currents examples/gulf_currents.nc --out gulf.geojson
    driftfleet plot examples/gulf.json --currents examples/gulf_currents.nc --out gulf.png

The currents are synthetic but laid out exactly as Copernicus Marine (CMEMS) writes its
surface-current products: variables ``uo``/``vo`` (CF standard names eastward/northward_sea_
water_velocity, ``m s-1``, float32 with ``_FillValue`` NaN on land), dimensions (time, depth,
latitude, longitude), a depth axis of one level at 0.494 m and hours since 1950. A westward
coastal jet (like the Northern Current off Provence) follows a wavy coastline; land north of
the coast and a small island are NaN.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
LON = np.round(np.arange(3.9, 4.7 + 1e-9, 1 / 60), 6)
LAT = np.round(np.arange(42.9, 43.5 + 1e-9, 1 / 60), 6)
ISLAND = (4.30, 43.10, 0.03)
"""Centre lon, lat and radius (degrees) of the island."""


def coast(lon: np.ndarray) -> np.ndarray:
    """Latitude of the coastline at each longitude; land lies north of it."""
    return 43.33 + 0.04 * np.sin((lon - 3.9) * 2 * np.pi / 0.8)


def currents(lon: np.ndarray, lat: np.ndarray, hour: float = 0.0) -> tuple[np.ndarray, ...]:
    """(u, v) in m/s on the lon/lat grid (ny, nx), NaN on land: a westward jet 0.1 degrees off
    the coast, 0.7 m/s at its core, following the coastline, slowly strengthening with time."""
    x, y = np.meshgrid(lon, lat)
    offshore = coast(x) - y
    core = 0.7 * (1 + 0.1 * hour / 24) * np.exp(-(((offshore - 0.1) / 0.06) ** 2))
    slope = 0.04 * 2 * np.pi / 0.8 * np.cos((x - 3.9) * 2 * np.pi / 0.8)  # dlat/dlon of coast
    # Along the coast (towards the west): direction (-1, -slope) in degree space, scaled to
    # metres (a degree of longitude is cos(lat) of a degree of latitude).
    east, north = -np.cos(np.radians(y)), -slope
    norm = np.hypot(east, north)
    u, v = core * east / norm, core * north / norm
    land = (offshore < 0) | (
        np.hypot((x - ISLAND[0]) * np.cos(np.radians(y)), y - ISLAND[1]) < ISLAND[2]
    )
    u[land] = np.nan
    v[land] = np.nan
    return u, v


def cmems_dataset(hours: tuple[float, ...] = (0.0, 24.0)):  # type: ignore[no-untyped-def]
    """The example's currents as an xarray Dataset in CMEMS layout."""
    import xarray as xr

    u = np.stack([currents(LON, LAT, h)[0] for h in hours])[:, None].astype(np.float32)
    v = np.stack([currents(LON, LAT, h)[1] for h in hours])[:, None].astype(np.float32)
    base = np.datetime64("2024-06-01T00:00:00")
    times = np.array([base + np.timedelta64(int(h), "h") for h in hours])
    dims = ("time", "depth", "latitude", "longitude")
    ds = xr.Dataset(
        {
            "uo": (
                dims,
                u,
                {
                    "standard_name": "eastward_sea_water_velocity",
                    "long_name": "Eastward velocity",
                    "units": "m s-1",
                    "valid_min": -5.0,
                    "valid_max": 5.0,
                },
            ),
            "vo": (
                dims,
                v,
                {
                    "standard_name": "northward_sea_water_velocity",
                    "long_name": "Northward velocity",
                    "units": "m s-1",
                    "valid_min": -5.0,
                    "valid_max": 5.0,
                },
            ),
        },
        coords={
            "time": ("time", times, {"standard_name": "time", "long_name": "Time", "axis": "T"}),
            "depth": (
                "depth",
                np.array([0.494025], dtype=np.float32),
                {
                    "standard_name": "depth",
                    "long_name": "Depth",
                    "units": "m",
                    "positive": "down",
                    "axis": "Z",
                },
            ),
            "latitude": (
                "latitude",
                LAT.astype(np.float32),
                {
                    "standard_name": "latitude",
                    "long_name": "Latitude",
                    "units": "degrees_north",
                    "axis": "Y",
                },
            ),
            "longitude": (
                "longitude",
                LON.astype(np.float32),
                {
                    "standard_name": "longitude",
                    "long_name": "Longitude",
                    "units": "degrees_east",
                    "axis": "X",
                },
            ),
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": "driftfleet example: coastal jet (synthetic)",
            "source": "examples/make_geo_example.py",
            "institution": "driftfleet",
        },
    )
    for name in ("uo", "vo"):
        ds[name].encoding.update(_FillValue=np.float32(np.nan), dtype="float32")
    ds["time"].encoding.update(
        units="hours since 1950-01-01", calendar="gregorian", dtype="float64"
    )
    return ds


SCENARIO = {
    "name": "Coastal jet off Provence (synthetic currents)",
    "crs": "EPSG:4326",
    "region": {"x_min": 4.0, "y_min": 43.0, "x_max": 4.6, "y_max": 43.36},
    "grid": {"cell_size": 500, "stencil": 16},
    "field": {"kind": "dataset", "id": "0" * 64},
    "obstacles": [
        {
            "kind": "geojson",
            "geometry": {
                "type": "Polygon",
                "coordinates": [
                    [[4.42, 43.05], [4.52, 43.05], [4.52, 43.12], [4.42, 43.12], [4.42, 43.05]],
                    [[4.45, 43.07], [4.49, 43.07], [4.49, 43.10], [4.45, 43.10], [4.45, 43.07]],
                ],
            },
        },
    ],
    "targets": [
        {"id": "T1", "position": [4.05, 43.20], "demands": ["survey"]},
        {"id": "T2", "position": [4.15, 43.28], "demands": ["survey", "sample"]},
        {"id": "T3", "position": [4.25, 43.05], "demands": ["sample"]},
        {"id": "T4", "position": [4.35, 43.22], "demands": ["survey"]},
        {"id": "T5", "position": [4.47, 43.15], "demands": ["sample"]},
        {"id": "T6", "position": [4.55, 43.24], "demands": ["survey", "sample"]},
        {"id": "T7", "position": [4.40, 43.02], "demands": ["survey"]},
        {"id": "T8", "position": [4.10, 43.08], "demands": ["sample"]},
    ],
    "vehicles": [
        {"id": "ASV1", "position": [4.58, 43.25], "capability": "survey", "speed": 1.5},
        {"id": "ASV2", "position": [4.02, 43.02], "capability": "survey", "speed": 1.5},
        {"id": "AUV1", "position": [4.30, 43.18], "capability": "sample", "speed": 1.0},
    ],
    "communication_range": None,
}
"""The example scenario; ``field.id`` is a placeholder that ``--currents`` replaces."""


def main(out: Path = HERE) -> int:
    nc = out / "gulf_currents.nc"
    cmems_dataset().to_netcdf(nc, engine="netcdf4", format="NETCDF4")
    (out / "gulf.json").write_text(json.dumps(SCENARIO, indent=1) + "\n")
    print(f"wrote {nc} ({nc.stat().st_size} bytes) and {out / 'gulf.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE))
