"""Idempotency-Key, listing and canceling on the embedded executor (the RQ backend is tested in
tests/integration/test_cancel_rq.py), and the one error model of every error answer."""

from __future__ import annotations

import time
from typing import Any

import pytest
from driftfleet.schemas import ErrorResponse, JobList
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from tests.conftest import small_scenario, wait_status

A, B = {"X-API-Key": "key-a"}, {"X-API-Key": "key-b"}
LONG = {"algorithm": "ga", "options": {"generations": 10**6, "population": 50}}
"""A GA run of minutes: long enough to be caught running and canceled."""


@pytest.fixture
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None, api_keys="key-a,key-b"))) as c:
        yield c


def _submit(
    client: TestClient, headers: dict[str, str], key: str | None = None, **body: Any
) -> Any:
    extra = {"Idempotency-Key": key} if key else {}
    return client.post(
        "/v1/jobs", json={"scenario": small_scenario(), **body}, headers={**headers, **extra}
    )


def _error(response: Any, status: int, code: str) -> ErrorResponse:
    assert response.status_code == status, response.text
    error = ErrorResponse.model_validate(response.json())
    assert error.code == code, error
    return error


def test_idempotency_key_same_body_same_job_other_body_409(client: TestClient) -> None:
    first = _submit(client, A, "order-17")
    again = _submit(client, A, "order-17")
    assert first.status_code == again.status_code == 202
    assert again.json()["id"] == first.json()["id"]
    assert again.headers["Location"] == first.headers["Location"]
    assert again.headers["Idempotent-Replayed"] == "true"
    assert "Idempotent-Replayed" not in first.headers
    error = _error(_submit(client, A, "order-17", seed=9), 409, "idempotency_key_reused")
    assert f"'{first.json()['id']}'" in error.message and error.path == [
        "header",
        "Idempotency-Key",
    ]
    # Keys are per API key: B's "order-17" is another job.
    assert _submit(client, B, "order-17").json()["id"] != first.json()["id"]
    # Without a key every POST is a new job.
    assert _submit(client, A).json()["id"] != _submit(client, A).json()["id"]
    listed = [j["id"] for j in client.get("/v1/jobs", headers=A).json()["jobs"]]
    assert listed.count(first.json()["id"]) == 1


def test_a_malformed_idempotency_key_is_422(client: TestClient) -> None:
    error = _error(_submit(client, A, "has space"), 422, "invalid_input")
    assert error.path == ["header", "Idempotency-Key"]


def test_list_is_newest_first_paginated_and_per_key(client: TestClient) -> None:
    mine = [_submit(client, A, algorithm="greedy").json()["id"] for _ in range(5)]
    theirs = _submit(client, B).json()["id"]
    seen: list[str] = []
    cursor = None
    while True:
        params: dict[str, Any] = {"limit": 2, **({"cursor": cursor} if cursor else {})}
        page = JobList.model_validate(client.get("/v1/jobs", params=params, headers=A).json())
        assert len(page.jobs) <= 2
        seen += [j.id for j in page.jobs]
        times = [j.created_at for j in page.jobs]
        assert times == sorted(times, reverse=True)  # type: ignore[type-var]
        cursor = page.next_cursor
        if cursor is None:
            break
    assert seen == mine[::-1]
    assert theirs not in seen
    assert [j["id"] for j in client.get("/v1/jobs", headers=B).json()["jobs"]] == [theirs]
    _error(client.get("/v1/jobs", params={"limit": 0}, headers=A), 422, "invalid_input")


def test_cancel_queued_and_running_jobs(client: TestClient) -> None:
    running = _submit(client, A, **LONG).json()["id"]
    queued = _submit(client, A, **LONG).json()["id"]  # one embedded worker: this one waits
    deadline = time.monotonic() + 30
    while client.get(f"/v1/jobs/{running}", headers=A).json()["status"] != "running":
        assert time.monotonic() < deadline
        time.sleep(0.02)
    # Another key cannot cancel (or see) them.
    _error(client.delete(f"/v1/jobs/{running}", headers=B), 404, "job_not_found")

    for job_id in (queued, running):
        r = client.delete(f"/v1/jobs/{job_id}", headers=A)
        assert r.status_code == 200 and r.json()["status"] == "canceled", r.text
        assert r.json()["error"]["code"] == "canceled"
        assert client.get(f"/v1/jobs/{job_id}", headers=A).json()["status"] == "canceled"
        error = _error(client.get(f"/v1/jobs/{job_id}/result", headers=A), 409, "canceled")
        assert error.job_status == "canceled"
    # Canceling twice is harmless.
    assert client.delete(f"/v1/jobs/{queued}", headers=A).json()["status"] == "canceled"

    # The running job really stopped: the only worker thread is free for the next job.
    started = time.monotonic()
    after = _submit(client, A, algorithm="greedy").json()["id"]
    assert wait_status(client, after, timeout=30, headers=A)["status"] == "succeeded"
    assert time.monotonic() - started < 30
    # A finished job cannot be canceled.
    error = _error(client.delete(f"/v1/jobs/{after}", headers=A), 409, "already_finished")
    assert error.job_status == "succeeded"


@pytest.mark.parametrize(
    ("method", "path", "headers", "status", "code"),
    [
        ("GET", "/v1/jobs/nope", A, 404, "job_not_found"),
        ("GET", "/v1/no-such-route", A, 404, "not_found"),
        ("PUT", "/v1/jobs", A, 405, "method_not_allowed"),
        ("GET", "/v1/jobs", {}, 401, "missing_api_key"),
        ("GET", "/v1/jobs", {"X-API-Key": "wrong"}, 401, "invalid_api_key"),
        ("GET", "/v1/jobs?limit=x", A, 422, "invalid_input"),
        ("GET", "/v1/jobs?limt=5", A, 422, "invalid_input"),
    ],
)
def test_every_error_is_an_error_response(
    client: TestClient, method: str, path: str, headers: dict[str, str], status: int, code: str
) -> None:
    _error(client.request(method, path, headers=headers), status, code)


def test_openapi_document_fits_generators(client: TestClient) -> None:
    doc = client.get("/openapi.json").json()
    ids = {
        op["operationId"]: (method, path)
        for path, ops in doc["paths"].items()
        for method, op in ops.items()
    }
    assert {
        "submit_job",
        "list_jobs",
        "get_job",
        "cancel_job",
        "get_job_result",
        "get_health",
    } <= set(ids)
    post = doc["paths"]["/v1/jobs"]["post"]
    assert "Location" in post["responses"]["202"]["headers"]
    assert [p["name"] for p in post["parameters"]] == ["Idempotency-Key"]
    result = doc["paths"]["/v1/jobs/{job_id}/result"]["get"]
    assert "format" not in [p["name"] for p in result["parameters"]]
    error_ref = {"$ref": "#/components/schemas/ErrorResponse"}
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            for status, answer in op["responses"].items():
                if int(status) >= 400:
                    assert answer["content"]["application/json"]["schema"] == error_ref, (
                        method,
                        path,
                        status,
                    )
            # Only a request with a body can be too large; without Redis only the job body
            # validation (a bounded pool) can answer 503.
            assert ("413" in op["responses"]) == (method == "post"), (method, path)
            assert ("503" in op["responses"]) == (path == "/v1/jobs" and method == "post"), (
                method,
                path,
            )
    properties = doc["components"]["schemas"]["Feature"]["properties"]["properties"]
    assert properties["discriminator"]["propertyName"] == "role"
