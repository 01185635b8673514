"""Currents across the antimeridian against a real `driftfleet serve` (issue 24, attack 8).

Small CMEMS-like CF files (uo/vo on longitude/latitude) covering only 170E..170W, written
with longitudes past 180 (170..190) or wrapped and sorted (-180..-170, 170..180): a mission at
0E is refused (before: served, with currents interpolated across 340 degrees of no data), and
regions on either side, and one spanning the antimeridian, are planned with the file's
current."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from tests.helpers.processes import free_port, start_api, wait_status

EAST = 0.6
"""The file's current, m/s eastward everywhere it has data."""


def dateline_file(wrapped: bool) -> bytes:
    import xarray as xr

    lon = np.arange(170.0, 190.01, 0.5)
    if wrapped:
        lon = np.sort((lon + 180.0) % 360.0 - 180.0)
    lat = np.arange(-5.0, 5.01, 0.5)
    shape = (1, lat.size, lon.size)
    ds = xr.Dataset(
        {
            "uo": (
                ("time", "latitude", "longitude"),
                np.full(shape, EAST, "f4"),
                {"standard_name": "eastward_sea_water_velocity", "units": "m s-1"},
            ),
            "vo": (
                ("time", "latitude", "longitude"),
                np.zeros(shape, "f4"),
                {"standard_name": "northward_sea_water_velocity", "units": "m s-1"},
            ),
        },
        coords={
            "time": ("time", np.array(["2024-06-01T00:00"], "datetime64[ns]")),
            "latitude": ("latitude", lat, {"standard_name": "latitude", "units": "degrees_north"}),
            "longitude": (
                "longitude",
                lon,
                {"standard_name": "longitude", "units": "degrees_east"},
            ),
        },
    )
    fd, path = tempfile.mkstemp(suffix=".nc")
    os.close(fd)
    try:
        ds.to_netcdf(path, engine="netcdf4")
        return Path(path).read_bytes()
    finally:
        os.unlink(path)


def scenario(dataset_id: str, x0: float, crs: str = "EPSG:4326") -> dict[str, Any]:
    """One vehicle, two targets east of it, over a 0.4 x 0.4 degree region from lon ``x0``
    (or, local with an origin, +-20 km around [x0, 0])."""
    if crs == "EPSG:4326":
        region = {"x_min": x0, "y_min": -0.2, "x_max": x0 + 0.4, "y_max": 0.2}
        at = [[x0 + 0.05, 0.0], [x0 + 0.2, 0.05], [x0 + 0.35, 0.0]]
        frame: dict[str, Any] = {"crs": crs}
    else:
        region = {"x_min": -20_000, "y_min": -20_000, "x_max": 20_000, "y_max": 20_000}
        at = [[-15_000.0, 0.0], [0.0, 5_000.0], [15_000.0, 0.0]]
        frame = {"crs": "local", "origin": [x0, 0.0]}
    return {
        **frame,
        "region": region,
        "grid": {"cell_size": 2000, "stencil": 16},
        "field": {"kind": "dataset", "id": dataset_id},
        "targets": [
            {"id": "T1", "position": at[1], "demands": ["survey"]},
            {"id": "T2", "position": at[2], "demands": ["survey"]},
        ],
        "vehicles": [{"id": "V1", "position": at[0], "capability": "survey", "speed": 1.0}],
    }


@pytest.fixture(scope="module")
def client() -> Iterator[httpx.Client]:
    port = free_port()
    with start_api(port), httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as c:
        yield c


def run(client: httpx.Client, sc: dict[str, Any]) -> dict[str, Any]:
    """The job's final status (or the 422 of its submission), as JSON."""
    r = client.post("/v1/jobs", json={"scenario": sc, "algorithm": "greedy", "seed": 0})
    if r.status_code == 422:
        return {"status": "refused", "error": r.json()}
    assert r.status_code == 202, r.text
    # Three-cell-wide grids plan in well under a second; 60 s covers a first numba compile.
    return wait_status(client, r.json()["id"], timeout=60)


@pytest.mark.parametrize("wrapped", [False, True], ids=["170..190", "sorted-wrapped"])
def test_dateline_dataset(client: httpx.Client, wrapped: bool) -> None:
    up = client.post(
        "/v1/datasets",
        content=dateline_file(wrapped),
        headers={"Content-Type": "application/x-netcdf"},
    )
    assert up.status_code == 201, up.text
    info = up.json()
    # RFC 7946 bounds across the antimeridian: west (170) above east (-170).
    assert info["bounds"][0] == 170.0 and info["bounds"][2] == -170.0, info

    far = run(client, scenario(info["id"], 0.0))
    assert far["status"] in ("failed", "refused"), far
    error = far["error"]
    assert "field" in error["path"] and "covers lon [170, -170]" in error["message"], error

    times = {}
    for name, sc in (
        ("east side", scenario(info["id"], 175.0)),
        ("west side", scenario(info["id"], -175.4)),
        ("across", scenario(info["id"], 180.0, crs="local")),
    ):
        done = run(client, sc)
        assert done["status"] == "succeeded", (name, done)
        fc = client.get(f"/v1/jobs/{done['id']}/result").json()
        times[name] = fc["summary"]["total_time"]
    # The same eastbound legs with a 0.6 m/s following current everywhere: equal times on
    # both sides, and far less than the 1 m/s vehicle's still-water time (~33 km / 1 m/s).
    assert times["east side"] == pytest.approx(times["west side"], rel=0.02), times
    assert times["east side"] < 33_000 / 1.4, times
    assert times["across"] < 30_000 / 1.4, times
