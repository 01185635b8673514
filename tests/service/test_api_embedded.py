"""The API on the embedded executor (no Redis): the contract end to end."""

from __future__ import annotations

from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from tests.geojson_check import assert_valid_result
from tests.helpers.processes import wait_status
from tests.helpers.scenarios import matrix_scenario, small_scenario


@pytest.fixture
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def test_submit_poll_result(client: TestClient) -> None:
    scenario = small_scenario()
    r = client.post("/v1/jobs", json={"scenario": scenario, "algorithm": "dtaa", "seed": 0})
    assert r.status_code == 202
    job = r.json()
    assert r.headers["Location"] == f"/v1/jobs/{job['id']}"
    assert job["status"] == "queued"
    status = wait_status(client, job["id"])
    assert status["status"] == "succeeded", status
    assert status["progress"] == 1.0 and status["error"] is None
    fc = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert_valid_result(fc, scenario)
    summary = client.get(f"/v1/jobs/{job['id']}/result", params={"format": "summary"}).json()
    assert summary == fc["summary"]
    assert summary["lower_bound"] <= summary["objective"]


def test_result_equals_in_process_solve(client: TestClient) -> None:
    from driftfleet.workers.pipeline import Context
    from driftfleet.workers.runtime.jobs import execute

    request = {"scenario": small_scenario(), "algorithm": "greedy", "seed": 3}
    job = client.post("/v1/jobs", json=request).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"
    fc = client.get(f"/v1/jobs/{job['id']}/result").json()
    local = execute(request, Context())["result"]
    assert fc["features"] == local["features"]
    for key in ("objective", "lower_bound", "paper_lower_bound", "routes", "q"):
        assert fc["summary"][key] == local["summary"][key]


def test_cost_matrix_scenario_has_straight_legs(client: TestClient) -> None:
    scenario = matrix_scenario()
    job = client.post("/v1/jobs", json={"scenario": scenario, "algorithm": "exact"}).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"
    fc = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert_valid_result(fc, scenario)
    # V1 -> T1 (10) -> T2 (10) is optimal; the reverse order costs 14 + 12.
    assert fc["summary"]["routes"] == {"V1": ["T1", "T2"]}
    assert fc["summary"]["objective"] == pytest.approx(20.0)
    route = next(f for f in fc["features"] if f["properties"]["role"] == "route")
    assert route["geometry"]["coordinates"] == [[0.0, 0.0], [0.0, 10.0], [10.0, 10.0]]


def test_unknown_job_is_404(client: TestClient) -> None:
    assert client.get("/v1/jobs/does-not-exist").status_code == 404
    assert client.get("/v1/jobs/does-not-exist/result").status_code == 404


@pytest.mark.parametrize(
    ("mutate", "loc", "fragment"),
    [
        (lambda s: s["vehicles"][0].update(speed=0), ["scenario", "vehicles", 0, "speed"], ""),
        (lambda s: s["grid"].update(stencil=12), ["scenario", "grid", "stencil"], ""),
        (lambda s: s["targets"][1].update(id="T1"), ["scenario", "targets", 1, "id"], "T1"),
        (
            lambda s: s["targets"][2].update(position=[5000, 5]),
            ["scenario", "targets", 2, "position"],
            "T3",
        ),
        (
            lambda s: s["targets"][0].update(demands=["Z"]),
            ["scenario", "targets", 0, "demands", 0],
            "'Z'",
        ),
        (lambda s: s["grid"].update(cell_size=0.5), ["scenario", "grid", "cell_size"], "cells"),
    ],
)
def test_invalid_input_names_the_field(
    client: TestClient, mutate: Any, loc: list, fragment: str
) -> None:
    scenario = small_scenario()
    mutate(scenario)
    r = client.post("/v1/jobs", json={"scenario": scenario})
    assert r.status_code == 422, r.text
    errors = r.json()["detail"]
    match = [e for e in errors if e["loc"][1:] == loc or e["loc"] == loc]
    assert match, errors
    assert fragment in match[0]["msg"]


def test_nan_token_is_422(client: TestClient) -> None:
    body = (
        '{"scenario": {"targets": [{"id": "T1", "position": [NaN, 1], "demands": ["A"]}],'
        ' "vehicles": [{"id": "V1", "position": [0, 0], "capability": "A"}],'
        ' "field": {"kind": "uniform", "velocity": [0, 0]}}}'
    )
    r = client.post("/v1/jobs", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422
    assert any(
        e["loc"][-3:] == ["targets", 0, "position"] or "position" in e["loc"]
        for e in r.json()["detail"]
    )


def test_obstacle_position_fails_the_job_naming_it(client: TestClient) -> None:
    scenario = small_scenario()
    scenario["targets"][2]["position"] = [410, 400]  # inside the obstacle [400,420]x[350,500]
    job = client.post("/v1/jobs", json={"scenario": scenario}).json()
    status = wait_status(client, job["id"])
    assert status["status"] == "failed"
    assert status["error"]["path"][:3] == ["scenario", "targets", 2]
    assert "T3" in status["error"]["message"]
    r = client.get(f"/v1/jobs/{job['id']}/result")
    assert r.status_code == 409 and r.json()["job_status"] == "failed"


def test_walled_in_target_is_unreachable_error(client: TestClient) -> None:
    scenario = small_scenario()
    scenario["obstacles"] = [  # a box of 10 m walls around T4 at (850, 850)
        {"kind": "rectangle", "x": [800, 810], "y": [800, 900]},
        {"kind": "rectangle", "x": [890, 900], "y": [800, 900]},
        {"kind": "rectangle", "x": [800, 900], "y": [800, 810]},
        {"kind": "rectangle", "x": [800, 900], "y": [890, 900]},
    ]
    scenario["grid"]["cell_size"] = 10
    job = client.post("/v1/jobs", json={"scenario": scenario}).json()
    status = wait_status(client, job["id"])
    assert status["status"] == "failed"
    assert status["error"]["code"] == "unreachable"
    assert "T4" in status["error"]["message"] and "'A'" in status["error"]["message"]


def test_body_over_limit_is_413_before_parsing() -> None:
    with TestClient(create_app(Settings(redis_url=None, max_body_bytes=1000))) as c:
        r = c.post(
            "/v1/jobs", content=b"{" + b" " * 5000, headers={"content-type": "application/json"}
        )
        assert r.status_code == 413
        assert "1000" in r.json()["message"] and r.json()["code"] == "payload_too_large"


def test_health_embedded(client: TestClient) -> None:
    body = client.get("/v1/health").json()
    assert body["status"] == "ok" and body["queue"] == "embedded"
    assert body["redis"] == "not_configured"


def test_docs_are_served_offline(client: TestClient) -> None:
    html = client.get("/docs").text
    assert "/static-docs/swagger-ui-bundle.js" in html and "cdn" not in html.lower()
    assert client.get("/static-docs/swagger-ui-bundle.js").status_code == 200
    redoc = client.get("/redoc").text
    assert "/static-docs/redoc.offline.js" in redoc and "fonts.googleapis" not in redoc
    js = client.get("/static-docs/redoc.offline.js")
    assert js.status_code == 200 and "cdn.redoc.ly" not in js.text
    schema = client.get("/openapi.json").json()
    scenario = schema["components"]["schemas"]["Scenario"]
    assert scenario["properties"]["targets"]["maxItems"] == 500
    assert scenario["properties"]["vehicles"]["maxItems"] == 100


def test_docs_example_runs_as_is(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    body = schema["paths"]["/v1/jobs"]["post"]["requestBody"]["content"]["application/json"]
    example = body["examples"]["small"]["value"]
    job = client.post("/v1/jobs", json=example).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"


def test_undefined_q_is_returned_as_null(client: TestClient) -> None:
    from tests.workers.test_pipeline import zero_bound_request

    job = client.post("/v1/jobs", json=zero_bound_request()).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"
    for fmt in ("geojson", "summary"):
        r = client.get(f"/v1/jobs/{job['id']}/result", params={"format": fmt})
        assert r.status_code == 200, r.text
    assert r.json()["paper_q"] is None


def test_the_largest_request_is_accepted_and_cells_stay_capped(client: TestClient) -> None:
    # The contract's maximum: 1,000,000 cells x 500 targets x 100 vehicles x 4 speeds. The
    # schema accepts it (no field-entries cap: memory no longer grows with the product);
    # only the cell count, which bounds planning time, is still limited.
    from driftfleet.schemas.jobs import JobRequest

    scenario = small_scenario()
    scenario["region"] = {"x_min": 0, "y_min": 0, "x_max": 1000, "y_max": 1000}
    scenario["grid"]["cell_size"] = 1.0
    scenario["targets"] = [
        {"id": f"T{i}", "position": [1 + (i % 25) * 40, 1 + (i // 25) * 40], "demands": ["A"]}
        for i in range(500)
    ]
    scenario["vehicles"] = [
        {
            "id": f"V{k}",
            "position": [5 + 9 * k, 995],
            "capability": "A",
            "speed": [1.0, 1.5, 2.0, 2.5][k % 4],
        }
        for k in range(100)
    ]
    request = JobRequest.model_validate({"scenario": scenario})
    assert len({v.speed for v in request.scenario.vehicles}) == 4
    scenario["grid"]["cell_size"] = 0.999  # 1002 x 1002 cells
    r = client.post("/v1/jobs", json={"scenario": scenario})
    assert r.status_code == 422
    error = next(e for e in r.json()["detail"] if e["type"] == "too_many_cells")
    assert error["loc"][-2:] == ["grid", "cell_size"] and "1004004 cells" in error["msg"]
