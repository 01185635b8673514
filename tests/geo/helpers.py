"""The geographic example (examples/make_geo_example.py) as datasets in several layouts."""

from __future__ import annotations

import copy
import importlib.util
import os
import tempfile
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from driftfleet.workers.geo import currents, datasets

ROOT = Path(__file__).resolve().parents[2]


def example() -> ModuleType:
    """examples/make_geo_example.py imported as a module."""
    spec = importlib.util.spec_from_file_location(
        "make_geo_example", ROOT / "examples" / "make_geo_example.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def to_bytes(ds: Any, fmt: str = "NETCDF4") -> bytes:
    """An xarray Dataset as NetCDF bytes (NETCDF4 or NETCDF3_CLASSIC)."""
    fd, path = tempfile.mkstemp(suffix=".nc")
    os.close(fd)
    try:
        ds.to_netcdf(path, engine="netcdf4", format=fmt)
        return Path(path).read_bytes()
    finally:
        os.unlink(path)


def cmems_bytes(fmt: str = "NETCDF4") -> bytes:
    return to_bytes(example().cmems_dataset(), fmt)


def hycom_layout(ds: Any) -> Any:
    """The same currents as HYCOM writes them: water_u/water_v without CF standard names, in
    cm/s, longitudes 0..360 in increasing order, dims (time, depth, lat, lon), two depth
    levels (the shallowest second), latitudes north to south."""
    import xarray as xr

    out = ds.rename({"uo": "water_u", "vo": "water_v", "latitude": "lat", "longitude": "lon"})
    out = out.assign_coords(
        lon=("lon", (out["lon"].values % 360.0).astype(np.float64), {"units": "degrees_east"})
    )
    out = out.sortby("lon").isel(lat=slice(None, None, -1))
    deeper = out.assign_coords(depth=("depth", [10.0])) * 0.5
    out = xr.concat([deeper, out.assign_coords(depth=("depth", [0.0]))], dim="depth")
    for name in ("water_u", "water_v"):
        attrs = {"units": "cm/s", "long_name": name.replace("_", " ")}
        out[name] = out[name] * 100.0
        out[name].attrs = attrs
        out[name].encoding = {"_FillValue": np.float32(-30000.0), "dtype": "float32"}
    return out


def scenario_with(dataset_id: str, **field: Any) -> dict[str, Any]:
    sc = copy.deepcopy(example().SCENARIO)
    sc["field"] = {"kind": "dataset", "id": dataset_id, **field}
    return sc


def store_with(*files: bytes) -> tuple[datasets.MemoryDatasets, list[str]]:
    """A memory dataset store holding ``files``, and their ids."""
    store = datasets.MemoryDatasets()
    ids = []
    for data in files:
        dataset_id = datasets.dataset_id(data)
        store.put(dataset_id, data, currents.info(data, dataset_id), None)
        ids.append(dataset_id)
    return store, ids
