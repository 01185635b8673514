"""GET /v1/jobs/{id}/map on the embedded executor: the page, its data, its errors."""

from __future__ import annotations

import json
import re
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet_client import DriftFleetClient
from fastapi.testclient import TestClient

from tests.conftest import small_scenario, wait_status

KEY, OTHER = "k-one", "k-two"


@pytest.fixture
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def embedded_data(page: str) -> dict[str, Any]:
    match = re.search(r'<script type="application/json" id="map-data">(.*?)</script>', page, re.S)
    assert match, "the page embeds its layers"
    data: dict[str, Any] = json.loads(match.group(1))
    return data


def test_map_of_a_finished_job_is_a_self_contained_page(client: TestClient) -> None:
    scenario = small_scenario(name="harbour </script><b>survey</b>")
    job = client.post("/v1/jobs", json={"scenario": scenario}).json()
    status = wait_status(client, job["id"])
    assert status["links"] == {
        "result": f"/v1/jobs/{job['id']}/result",
        "map": f"/v1/jobs/{job['id']}/map",
    }
    r = client.get(status["links"]["map"])
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    page = r.text
    # Nothing to fetch: no src/href to any URL, and a policy that forbids every request.
    assert not re.search(r"\b(src|href)\s*=", page)
    policy = r.headers["content-security-policy"]
    assert "default-src 'none'" in policy and "script-src 'sha256-" in policy
    data = embedded_data(page)
    result = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert data["legend"]["q"] == result["summary"]["q"]
    assert data["name"] == scenario["name"]  # decoded intact, yet could not close the tag
    assert page.count("</script>") == 2
    assert {r["vehicle"] for r in data["routes"]} == {"V1", "V2", "V3"}
    assert data["field"] is not None and data["obstacles"]


def test_map_is_404_for_unknown_jobs_and_409_for_failed_ones(client: TestClient) -> None:
    assert client.get("/v1/jobs/nope/map").status_code == 404
    scenario = small_scenario()
    scenario["targets"][2]["position"] = [410, 400]  # inside the obstacle
    job = client.post("/v1/jobs", json={"scenario": scenario}).json()
    assert wait_status(client, job["id"])["status"] == "failed"
    r = client.get(f"/v1/jobs/{job['id']}/map")
    assert r.status_code == 409 and r.json()["job_status"] == "failed"


def test_map_is_409_while_the_job_runs() -> None:
    # One worker busy with a long GA (stopped by its 2 s deadline, so no thread outlives the
    # test for long): the second job waits in the queue.
    settings = Settings(redis_url=None, embedded_workers=1, job_timeout_s=2)
    with TestClient(create_app(settings)) as client:
        slow = {"scenario": small_scenario(), "algorithm": "ga", "options": {"generations": 200000}}
        client.post("/v1/jobs", json=slow)
        job = client.post("/v1/jobs", json={"scenario": small_scenario()}).json()
        r = client.get(f"/v1/jobs/{job['id']}/map")
        assert r.status_code == 409
        assert r.json()["code"] == "not_ready"


def test_map_is_visible_to_its_key_only() -> None:
    with TestClient(create_app(Settings(redis_url=None, api_keys=f"{KEY},{OTHER}"))) as client:
        mine = {"X-API-Key": KEY}
        job = client.post("/v1/jobs", json={"scenario": small_scenario()}, headers=mine).json()
        assert wait_status(client, job["id"], headers=mine)["status"] == "succeeded"
        assert client.get(f"/v1/jobs/{job['id']}/map", headers=mine).status_code == 200
        other = client.get(f"/v1/jobs/{job['id']}/map", headers={"X-API-Key": OTHER})
        assert other.status_code == 404
        assert client.get(f"/v1/jobs/{job['id']}/map").status_code == 401


def test_map_route_is_documented(client: TestClient) -> None:
    doc = client.get("/openapi.json").json()
    operation = doc["paths"]["/v1/jobs/{job_id}/map"]["get"]
    assert "text/html" in operation["responses"]["200"]["content"]
    assert {"404", "409"} <= set(operation["responses"])
    assert "/v1/jobs/{id}/map" in doc["info"]["description"]
    assert "links" in doc["components"]["schemas"]["JobStatus"]["properties"]


def test_sdk_map_url_points_at_the_page(client: TestClient) -> None:
    sdk = DriftFleetClient(http_client=client, max_retries=0)
    job = sdk.submit(small_scenario())
    sdk.wait(job.id)
    url = sdk.map_url(job.id)
    assert url == f"{sdk.base_url}/v1/jobs/{job.id}/map"
    assert sdk.status(job.id).links is not None
    assert client.get(url).status_code == 200
    assert (
        DriftFleetClient("http://ship:8000/").map_url("a/b") == "http://ship:8000/v1/jobs/a%2Fb/map"
    )
