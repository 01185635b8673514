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
    # Nothing to fetch: no tag loads a URL (Leaflet and our script and style are inlined), and
    # a policy that forbids every request.
    tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", page)
    assert tags and not [t for t in tags if re.search(r"\b(src|href)\s*=", t)], tags
    assert "L.CRS.Simple" in page and "leaflet-container" in page  # Leaflet, vendored
    policy = r.headers["content-security-policy"]
    assert "default-src 'none'" in policy and "script-src 'sha256-" in policy
    assert "img-src data:;" in policy  # no basemap unless DRIFTFLEET_MAP_TILE_URL sets one
    data = embedded_data(page)
    result = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert data["legend"]["q"] == result["summary"]["q"]
    assert data["name"] == scenario["name"]  # decoded intact, yet could not close the tag
    assert page.count("</script>") == 3  # the data, Leaflet, map.js
    assert {r["vehicle"] for r in data["routes"]} == {"V1", "V2", "V3"}
    assert data["field"] is not None and data["obstacles"]


def test_map_of_a_job_in_a_changing_current_carries_its_frames(client: TestClient) -> None:
    from tests.map_cases import tide_scenario

    job = client.post("/v1/jobs", json={"scenario": tide_scenario()}).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"
    data = embedded_data(client.get(f"/v1/jobs/{job['id']}/map").text)
    assert data["time_dependent"] is True
    field = data["field"]
    assert field["times"][:3] == [0.0, 300.0, 600.0] and len(field["frames"]) == 4
    assert [set(f["u"]) for f in field["frames"][:3]] == [{0.3}, {0.0}, {-0.3}]
    assert all(r["track"] for r in data["routes"] if len(r["coordinates"]) > 1)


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


def test_a_basemap_is_admitted_by_the_policy_for_geographic_maps_only() -> None:
    from driftfleet.service.routes.maps import basemap, map_page, tile_origin
    from driftfleet.workers.outputs.map_layers import map_layers

    from tests.map_cases import geographic_case, local_case

    url = "https://{s}.tile.openstreetmap.org/{z}/{x}/{y}.png"
    assert tile_origin(url) == "https://*.tile.openstreetmap.org"
    assert tile_origin("http://127.0.0.1:8080/t/{z}/{x}/{y}.png") == "http://127.0.0.1:8080"
    tiles = basemap(Settings(map_tile_url=url, map_tile_attribution="© OpenStreetMap"))
    assert tiles == {"url": url, "attribution": "© OpenStreetMap"}
    assert basemap(Settings()) is None  # the default: no tiles, no host
    page, policy = map_page(map_layers(*geographic_case()), tiles)
    assert "img-src data: https://*.tile.openstreetmap.org;" in policy
    assert embedded_data(page)["basemap"] == tiles
    # Local metres have no place on the Earth: never a basemap under them.
    page, policy = map_page(map_layers(*local_case()), tiles)
    assert "img-src data:;" in policy and embedded_data(page)["basemap"] is None
    with pytest.raises(ValueError, match="map_tile_url"):
        Settings(map_tile_url="javascript:alert(1)")
