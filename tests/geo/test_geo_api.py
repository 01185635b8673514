"""Datasets and exports through the HTTP API (embedded executor) and the SDK."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import gpxpy
import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet_client import DriftFleetClient, UnprocessableEntityError
from fastapi.testclient import TestClient

from tests.conftest import small_scenario, wait_status
from tests.geo.helpers import cmems_bytes, example, scenario_with, to_bytes

NETCDF = {"Content-Type": "application/x-netcdf"}


@pytest.fixture
def client() -> Iterator[TestClient]:
    with TestClient(
        create_app(Settings(redis_url=None, api_keys="k1,k2", max_dataset_bytes=200_000))
    ) as c:
        c.headers["X-API-Key"] = "k1"
        yield c


def finished(client: TestClient, body: dict[str, Any]) -> str:
    job = client.post("/v1/jobs", json=body)
    assert job.status_code == 202, job.text
    status = wait_status(client, job.json()["id"], timeout=60)
    assert status["status"] == "succeeded", status
    return str(job.json()["id"])


def test_upload_describe_visibility_and_limits(client: TestClient) -> None:
    data = cmems_bytes()
    first = client.post("/v1/datasets", content=data, headers=NETCDF)
    assert first.status_code == 201, first.text
    meta = first.json()
    assert first.headers["Location"] == f"/v1/datasets/{meta['id']}"
    assert meta["u"] == "uo" and meta["v"] == "vo" and meta["bytes"] == len(data)
    assert meta["bounds"] == [3.9, 42.9, 4.7, 43.5] and meta["shape"] == [37, 49]
    assert meta["times"] == ["2024-06-01T00:00:00Z", "2024-06-02T00:00:00Z"]
    again = client.post("/v1/datasets", content=data, headers=NETCDF)
    assert again.json()["id"] == meta["id"], "content-addressed"
    assert client.get(f"/v1/datasets/{meta['id']}").json() == meta
    other = client.get(f"/v1/datasets/{meta['id']}", headers={"X-API-Key": "k2"})
    assert other.status_code == 404
    assert client.get("/v1/datasets/" + "0" * 64).status_code == 404
    too_big = client.post("/v1/datasets", content=b"\0" * 200_001, headers=NETCDF)
    assert too_big.status_code == 413 and "200000" in too_big.json()["message"]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"CDF\x01 truncated", "not a readable NetCDF file"),
        (b"", "not a readable NetCDF file"),
        (
            to_bytes(example().cmems_dataset().rename({"uo": "x", "vo": "y"}).drop_attrs()),
            "uo/vo, water_u/water_v, u/v",
        ),
    ],
)
def test_bad_files_are_422_saying_what_was_looked_for(
    client: TestClient, data: bytes, message: str
) -> None:
    answer = client.post("/v1/datasets", content=data, headers=NETCDF)
    assert answer.status_code == 422
    detail = answer.json()["detail"][0]
    assert detail["loc"] == ["body"] and message in detail["msg"]
    assert "/tmp" not in detail["msg"]


def test_geographic_job_geojson_gpx_qgc(client: TestClient) -> None:
    dataset_id = client.post("/v1/datasets", content=cmems_bytes(), headers=NETCDF).json()["id"]
    job_id = finished(client, {"scenario": scenario_with(dataset_id)})
    result = client.get(f"/v1/jobs/{job_id}/result")
    assert result.headers["content-type"] == "application/geo+json"
    fc = result.json()
    assert fc["summary"]["crs"] == "EPSG:4326"
    gpx = client.get(f"/v1/jobs/{job_id}/result", params={"format": "gpx"})
    assert gpx.status_code == 200 and gpx.headers["content-type"].startswith("application/gpx+xml")
    assert len(gpxpy.parse(gpx.text).routes) == len(fc["summary"]["routes"]) - sum(
        1 for r in fc["summary"]["routes"].values() if not r
    )
    vehicle = next(v for v, r in fc["summary"]["routes"].items() if r)
    plan = client.get(f"/v1/jobs/{job_id}/result", params={"format": "qgc", "vehicle": vehicle})
    assert plan.status_code == 200 and plan.json()["fileType"] == "Plan"
    missing = client.get(f"/v1/jobs/{job_id}/result", params={"format": "qgc"})
    assert missing.status_code == 409 and "vehicle" in missing.json()["message"]


def test_local_results_refuse_exports_with_409(client: TestClient) -> None:
    job_id = finished(client, {"scenario": small_scenario()})
    result = client.get(f"/v1/jobs/{job_id}/result")
    assert result.headers["content-type"] == "application/json"
    assert result.json()["summary"]["crs"] == "local"
    for params in ({"format": "gpx"}, {"format": "qgc", "vehicle": "V1"}):
        answer = client.get(f"/v1/jobs/{job_id}/result", params=params)
        assert answer.status_code == 409
        assert "local metres" in answer.json()["message"]


def test_unknown_dataset_fails_the_job_with_its_path(client: TestClient) -> None:
    job = client.post("/v1/jobs", json={"scenario": scenario_with("ab" * 32)}).json()
    status = wait_status(client, job["id"], timeout=30)
    assert status["status"] == "failed"
    assert status["error"]["path"] == ["scenario", "field", "id"]


def test_dataset_field_needs_a_place_on_the_earth(client: TestClient) -> None:
    scenario = small_scenario(field={"kind": "dataset", "id": "ab" * 32})
    answer = client.post("/v1/jobs", json={"scenario": scenario})
    assert answer.status_code == 422
    assert answer.json()["detail"][0]["loc"] == ["body", "scenario", "field"]


def test_sdk_upload_solve_export(client: TestClient, tmp_path: Any) -> None:
    path = tmp_path / "currents.nc"
    path.write_bytes(cmems_bytes())
    with DriftFleetClient(http_client=client, api_key="k1") as sdk:
        info = sdk.upload_dataset(path)
        assert sdk.dataset(info.id) == info and info.u == "uo"
        fc = sdk.solve(scenario_with(info.id), progress=False, timeout=60)
        assert fc.summary.crs == "EPSG:4326"
        job = sdk.submit(scenario_with(info.id))
        sdk.wait(job.id, timeout=60)
        gpx = sdk.export(job.id, "gpx")
        assert gpxpy.parse(gpx).routes
        vehicle = next(v for v, r in fc.summary.routes.items() if r)
        assert json.loads(sdk.export(job.id, "qgc", vehicle=vehicle))["fileType"] == "Plan"
        with pytest.raises(UnprocessableEntityError):
            sdk.upload_dataset(b"junk")


def test_async_sdk_upload_and_describe() -> None:
    import asyncio

    import httpx
    from driftfleet_client import AsyncDriftFleetClient

    app = create_app(Settings(redis_url=None))

    async def run() -> None:
        transport = httpx.ASGITransport(app=app)
        async with (
            httpx.AsyncClient(transport=transport, base_url="http://t") as http,
            AsyncDriftFleetClient(http_client=http) as sdk,
        ):
            info = await sdk.upload_dataset(cmems_bytes())
            assert (await sdk.dataset(info.id)).shape == (37, 49)

    asyncio.run(run())
