"""Hostile NetCDF uploads against a real `driftfleet serve` (issue 24, attacks 1, 2, 6, 7):
corrupted NetCDF-4 files uploaded at once, decompression bombs, millions of time steps,
thousands of variables, NaN coordinates. Each is refused within seconds, the server lives on,
and neither it nor its reader processes grow by more than a bounded amount."""

from __future__ import annotations

import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from tests.conftest import ROOT, TEST_REDIS_URL
from tests.robustness.conftest import children
from tests.robustness.server import serve

NC = {"Content-Type": "application/x-netcdf"}
GROWTH_MIB = 200
"""Most the server and its readers may grow by (peak) for one hostile file."""


def peak_mib(pid: int) -> float:
    """Peak resident memory of a process so far (VmHWM), MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


def family_peaks(pid: int) -> dict[int, float]:
    """Peak memory of the server and each of its child processes (the dataset readers)."""
    pids = [pid, *children(pid)]
    out = {}
    for p in pids:
        try:
            out[p] = peak_mib(p)
        except (OSError, AssertionError):
            continue
    return out


def written(build: Any) -> bytes:
    """NetCDF-4 bytes of what ``build(path)`` writes with netCDF4."""
    fd, path = tempfile.mkstemp(suffix=".nc")
    os.close(fd)
    try:
        build(path)
        return Path(path).read_bytes()
    finally:
        os.unlink(path)


def bomb(path: str, n: int = 10_000, hidden: bool = False) -> None:
    """An n x n zlib-compressed field of zeros: under 1 MB on disk, n*n*8 bytes as float64.
    ``hidden``: beside a small valid uo/vo pair, as extra variables bomb_u/bomb_v."""
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        for name, size in (("lat", n), ("lon", n)):
            nc.createDimension(name, size)
            var = nc.createVariable(name, "f8", (name,), zlib=True)
            var[:] = np.linspace(-80 if name == "lat" else -170, 80 if name == "lat" else 170, size)
            var.units = "degrees_north" if name == "lat" else "degrees_east"
        names = ("bomb_u", "bomb_v") if hidden else ("uo", "vo")
        for name in names:
            var = nc.createVariable(name, "f4", ("lat", "lon"), zlib=True, chunksizes=(1000, 1000))
            var.units = "m s-1"  # never written: the fill value, compressed to nothing
        if hidden:
            for name, size in (("la", 5), ("lo", 6)):
                nc.createDimension(name, size)
                var = nc.createVariable(name, "f8", (name,))
                var[:] = np.linspace(10, 11, size)
                var.units = "degrees_north" if name == "la" else "degrees_east"
            for name in ("uo", "vo"):
                var = nc.createVariable(name, "f4", ("la", "lo"))
                var[:] = 0.1
                var.units = "m s-1"


@pytest.fixture(scope="module")
def server() -> Any:
    from driftfleet.service.settings import Settings

    settings = Settings(redis_url=TEST_REDIS_URL, queue_name="dataset-attacks")
    with (
        serve(settings) as (url, process),
        httpx.Client(base_url=url, timeout=30) as client,
    ):
        # Warm the readers up (the first spawn imports xarray: seconds, not the attack).
        good = (ROOT / "examples" / "gulf_currents.nc").read_bytes()
        with ThreadPoolExecutor(2) as pool:
            for r in pool.map(
                lambda _: client.post("/v1/datasets", content=good, headers=NC), range(2)
            ):
                assert r.status_code == 201, r.text
        yield client, process


def test_concurrent_corrupted_netcdf4_uploads(server: Any) -> None:
    """Attack 1: 8 copies of the example NetCDF-4 file with 8 random bytes appended (or, for
    half of them, written over its middle), uploaded at once, in 5 rounds. Each is answered
    (201 if HDF5 still reads it, else 422), never a crash: the API never runs HDF5 itself,
    and readers run one file each."""
    client, process = server
    good = (ROOT / "examples" / "gulf_currents.nc").read_bytes()
    rng = np.random.default_rng(0)
    statuses = []
    started = time.monotonic()
    for _ in range(5):
        files = [good + rng.bytes(8) for _ in range(4)]
        for _ in range(4):  # and 8 random bytes written over the file's middle
            at = int(rng.integers(len(good) // 4, len(good) - 8))
            files.append(good[:at] + rng.bytes(8) + good[at + 8 :])
        with ThreadPoolExecutor(8) as pool:
            answers = list(
                pool.map(lambda f: client.post("/v1/datasets", content=f, headers=NC), files)
            )
        statuses += [r.status_code for r in answers]
        assert all(r.status_code in (201, 422) for r in answers), [r.text for r in answers]
    took = time.monotonic() - started
    assert process.poll() is None
    assert client.get("/v1/health").status_code == 200
    print(
        f"\n40 corrupted uploads (8 at a time): {took:.1f} s, "
        f"{statuses.count(201)} x 201, {statuses.count(422)} x 422"
    )
    assert took < 60


@pytest.mark.parametrize("hidden", [False, True], ids=["bomb", "hidden-bomb"])
def test_decompression_bomb_upload(server: Any, hidden: bool) -> None:
    """Attack 2: a file of about 1 MB declaring 10000 x 10000 compressed zeros (as the current,
    or hidden as extra variables beside a small valid pair) is refused from its header, fast,
    and neither the server nor a reader grows by more than GROWTH_MIB."""
    client, process = server
    data = written(lambda p: bomb(p, hidden=hidden))
    assert len(data) < 2_000_000
    before = family_peaks(process.pid)
    started = time.monotonic()
    r = client.post("/v1/datasets", content=data, headers=NC)
    took = time.monotonic() - started
    after = family_peaks(process.pid)
    assert r.status_code == 422 and r.json()["code"] == "dataset_too_large", r.text
    assert "10000 x 10000" in r.json()["message"]
    growth = max(after[p] - before.get(p, 0.0) for p in after)  # a new reader: its whole peak
    print(
        f"\n{len(data) / 1e3:.0f} kB bomb ({'hidden' if hidden else 'u/v'}): "
        f"{took * 1000:.0f} ms, peak growth {growth:.0f} MiB"
    )
    assert took < 3 and growth < GROWTH_MIB, (took, growth)


def many_times(path: str, steps: int = 2_000_000) -> None:
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        for name, size in (("time", steps), ("lat", 3), ("lon", 3)):
            nc.createDimension(name, size)
        t = nc.createVariable("time", "f8", ("time",), zlib=True)
        t.units = "seconds since 2024-01-01"
        t[:] = np.arange(steps, dtype=float)
        for name in ("lat", "lon"):
            var = nc.createVariable(name, "f8", (name,))
            var[:] = [10.0, 10.5, 11.0]
        nc["lat"].units, nc["lon"].units = "degrees_north", "degrees_east"
        for name in ("uo", "vo"):
            nc.createVariable(
                name, "f4", ("time", "lat", "lon"), zlib=True, chunksizes=(10_000, 3, 3)
            )


def many_variables(path: str, count: int = 3_000) -> None:
    import netCDF4

    with netCDF4.Dataset(path, "w") as nc:
        for name in ("lat", "lon"):
            nc.createDimension(name, 3)
            var = nc.createVariable(name, "f8", (name,))
            var[:] = [10.0, 10.5, 11.0]
        nc["lat"].units, nc["lon"].units = "degrees_north", "degrees_east"
        for i in range(count):
            nc.createVariable(f"extra_{i}", "f4", ("lat", "lon"))
        for name in ("uo", "vo"):
            nc.createVariable(name, "f4", ("lat", "lon"))[:] = 0.1


@pytest.mark.parametrize(
    ("build", "needle"),
    [(many_times, "2,000,000 steps"), (many_variables, "3004 variables")],
    ids=["2M-time-steps", "3000-variables"],
)
def test_amplification_refused_fast(server: Any, build: Any, needle: str) -> None:
    """Attack 6: 2,000,000 time steps, or 3,000 extra variables, are refused from the header
    within seconds; meanwhile another upload is not held up behind them."""
    client, _ = server
    data = written(build)
    good = (ROOT / "examples" / "gulf_currents.nc").read_bytes()
    with ThreadPoolExecutor(2) as pool:
        started = time.monotonic()
        hostile = pool.submit(client.post, "/v1/datasets", content=data, headers=NC)
        other = pool.submit(client.post, "/v1/datasets", content=good, headers=NC)
        r, ok = hostile.result(), other.result()
        took = time.monotonic() - started
    assert r.status_code == 422 and r.json()["code"] == "dataset_too_large", r.text
    assert needle in r.json()["message"], r.json()["message"]
    assert ok.status_code == 201
    print(f"\n{len(data) / 1e3:.0f} kB file, {needle}: refused in {took * 1000:.0f} ms")
    # Opening a header of 3,000 variables costs the NetCDF C library itself about 1.1 s (of
    # the 30-40 s it took before); the bound leaves room for a loaded 2-core machine (seen:
    # up to 5 s at a load average of 6).
    assert took < 10, took


def test_read_time_budget_kills_the_reader() -> None:
    """A read over DRIFTFLEET_DATASET_READ_TIMEOUT_S (here 0.3 s: the 3,000-variable header
    takes longer) is 422 dataset_read_timeout; its reader is killed and replaced, and the
    next upload is read as usual."""
    from driftfleet.service.settings import Settings

    settings = Settings(redis_url=TEST_REDIS_URL, queue_name="dataset-budget")
    slow = written(many_variables)
    good = (ROOT / "examples" / "gulf_currents.nc").read_bytes()
    with (
        serve(settings, DRIFTFLEET_DATASET_READ_TIMEOUT_S="0.3") as (url, process),
        httpx.Client(base_url=url, timeout=30) as client,
    ):
        started = time.monotonic()
        r = client.post("/v1/datasets", content=slow, headers=NC)
        took = time.monotonic() - started
        assert r.status_code == 422 and r.json()["code"] == "dataset_read_timeout", r.text
        assert client.post("/v1/datasets", content=good, headers=NC).status_code == 201
        assert process.poll() is None
    print(f"\nread budget 0.3 s: 422 after {took:.1f} s (the reader's start-up included)")


def test_non_finite_coordinates_are_never_stored(server: Any) -> None:
    """Attack 7: longitudes or latitudes holding NaN or Inf, or latitudes past 90, are 422
    before anything is stored (a GET of the id is 404, not a 500)."""
    import hashlib

    import xarray as xr

    client, _ = server
    for axis, bad in (("longitude", np.nan), ("latitude", np.inf), ("latitude", 95.0)):
        lon = np.linspace(10.0, 11.0, 4)
        lat = np.linspace(40.0, 41.0, 3)
        (lon if axis == "longitude" else lat)[1] = bad
        ds = xr.Dataset(
            {
                n: (("latitude", "longitude"), np.full((3, 4), 0.2), {"units": "m s-1"})
                for n in ("uo", "vo")
            },
            coords={
                "longitude": ("longitude", lon, {"units": "degrees_east"}),
                "latitude": ("latitude", lat, {"units": "degrees_north"}),
            },
        )
        data = written(lambda p: ds.to_netcdf(p, engine="netcdf4"))  # noqa: B023
        r = client.post("/v1/datasets", content=data, headers=NC)
        assert r.status_code == 422 and r.json()["path"] == ["body"], r.text
        assert axis in r.json()["message"]
        missing = client.get(f"/v1/datasets/{hashlib.sha256(data).hexdigest()}")
        assert missing.status_code == 404, missing.text
