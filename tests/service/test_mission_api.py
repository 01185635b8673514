"""Mission constraints over HTTP (embedded executor): objective beside algorithm, 422s that
name the algorithm and the constraint before queueing, and infeasible jobs."""

from __future__ import annotations

from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet_client import DriftFleetClient
from fastapi.testclient import TestClient

from tests.conftest import small_scenario, wait_status
from tests.geojson_check import assert_valid_result


@pytest.fixture
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def test_makespan_job_succeeds(client: TestClient) -> None:
    scenario = small_scenario()
    scenario["targets"][0]["service_time"] = 90
    scenario["vehicles"][0]["end"] = [100, 100]
    body = {"scenario": scenario, "algorithm": "exact", "objective": "makespan"}
    job = client.post("/v1/jobs", json=body).json()
    assert wait_status(client, job["id"])["status"] == "succeeded"
    fc = client.get(f"/v1/jobs/{job['id']}/result").json()
    assert_valid_result(fc, scenario)
    s = fc["summary"]
    assert s["objective_kind"] == "makespan" and s["objective"] == s["makespan"]
    assert s["lower_bound"] <= s["makespan"] <= s["total_time"]
    assert s["paper_q"] is None


@pytest.mark.parametrize(
    ("edit", "loc", "words"),
    [
        ({"vehicles": {0: {"endurance": 5000}}}, ["body", "algorithm"], ["ga", "endurance"]),
        ({"vehicles": {1: {"end": [10, 10]}}}, ["body", "algorithm"], ["ga", "end"]),
        ({"targets": {2: {"service_time": 30}}}, ["body", "algorithm"], ["ga", "service_time"]),
        (
            {"targets": {1: {"time_window": [None, 900]}}},
            ["body", "algorithm"],
            ["ga", "time_window (scenario.targets.1.time_window)"],
        ),
        ({"targets": {0: {"prize": 0}}}, ["body", "algorithm"], ["ga", "prize"]),
        (
            {"vehicles": {1: {"available_from": 60}}},
            ["body", "algorithm"],
            ["ga", "available_from"],
        ),
        ({}, ["body", "objective"], ["ga", "makespan"]),
    ],
)
def test_ga_refuses_with_422_naming_algorithm_and_constraint(
    client: TestClient, edit: dict[str, Any], loc: list[Any], words: list[str]
) -> None:
    scenario = small_scenario()
    for kind, items in edit.items():
        for i, fields in items.items():
            scenario[kind][i].update(fields)
    objective = "total_time" if edit else "makespan"
    r = client.post(
        "/v1/jobs", json={"scenario": scenario, "algorithm": "ga", "objective": objective}
    )
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert [d["loc"] for d in detail] == [loc]
    assert all(w in detail[0]["msg"] for w in words), detail


@pytest.mark.parametrize(
    ("field", "value", "loc"),
    [
        ("endurance", -1, ["vehicles", 0, "endurance"]),
        ("endurance", "long", ["vehicles", 0, "endurance"]),
        ("end", [5000, 5000], ["vehicles", 0, "end"]),
    ],
)
def test_bad_constraints_are_422_with_their_path(
    client: TestClient, field: str, value: Any, loc: list[Any]
) -> None:
    scenario = small_scenario()
    scenario["vehicles"][0][field] = value
    r = client.post("/v1/jobs", json={"scenario": scenario})
    assert r.status_code == 422
    want = ["body", "scenario", *loc]
    assert any(d["loc"][: len(want)] == want for d in r.json()["detail"]), r.json()


def test_unknown_objective_is_422(client: TestClient) -> None:
    r = client.post("/v1/jobs", json={"scenario": small_scenario(), "objective": "fastest"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "objective"]


def test_infeasible_job_fails_with_code_infeasible(client: TestClient) -> None:
    scenario = small_scenario()
    for v in scenario["vehicles"]:
        v["endurance"] = 300
    job = client.post("/v1/jobs", json={"scenario": scenario, "algorithm": "exact"}).json()
    status = wait_status(client, job["id"])
    assert status["status"] == "failed"
    assert status["error"]["code"] == "infeasible"
    assert status["error"]["path"][:2] == ["scenario", "targets"]
    assert "cannot be served" in status["error"]["message"]


def test_sdk_sends_the_objective(client: TestClient) -> None:
    with DriftFleetClient("http://testserver", http_client=client) as sdk:
        fc = sdk.solve(
            small_scenario(), algorithm="greedy", objective="makespan", progress=False, timeout=60
        )
    assert fc.summary.objective_kind == "makespan"
    assert fc.summary.objective == fc.summary.makespan
