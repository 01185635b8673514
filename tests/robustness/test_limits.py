"""Limits: body size (413 before parsing), schema caps, and the job timeout on a real worker."""

from __future__ import annotations

import time
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from driftfleet import limits
from tests.helpers.processes import start_worker, stop, wait_status
from tests.helpers.scenarios import matrix_scenario, small_scenario


@pytest.fixture
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def test_default_body_limit_is_a_few_mib() -> None:
    assert 1 << 20 <= Settings().max_body_bytes <= 16 << 20


def test_oversized_body_is_413_before_parsing(rq_settings: Any, redis_conn: Any) -> None:
    settings = rq_settings.model_copy(update={"max_body_bytes": 64 * 1024})
    with TestClient(create_app(settings)) as client:
        # Not even JSON: a 413, not a 422, shows nothing parsed it.
        r = client.post(
            "/v1/jobs", content=b"x" * (65 * 1024), headers={"content-type": "application/json"}
        )
        assert r.status_code == 413 and str(64 * 1024) in r.json()["message"]
        assert redis_conn.llen(f"rq:queue:{settings.queue_name}") == 0

        # Chunked, without Content-Length: counted as it arrives.
        def chunks() -> Any:
            for _ in range(100):
                yield b" " * 1024

        r = client.post("/v1/jobs", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        # Just under the limit is parsed as usual.
        ok = client.post("/v1/jobs", json={"scenario": matrix_scenario()})
        assert ok.status_code == 202


def _zigzags(scenario: dict[str, Any]) -> None:
    """Sawtooth polygons (the closing edge on y = 0) whose every other edge spans the whole
    1,000-row grid: 21 x ~1,000 edges x 1,000 rows, just over the crossing limit, though each
    is within the vertex limit."""
    scenario["grid"]["cell_size"] = 1.0
    n = limits.MAX_POLYGON_VERTICES - 1  # odd: first and last vertex on y = 0
    scenario["obstacles"] = [
        {"kind": "polygon", "vertices": [[10 + k + i * 0.01, (k % 2) * 1000.0] for k in range(n)]}
        for i in range(limits.MAX_POLYGON_ROW_CROSSINGS // (n * 1000) + 1)
    ]


def _ids(prefix: str, n: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(n)]


@pytest.mark.parametrize(
    ("mutate", "loc"),
    [
        (
            lambda s: s.update(
                targets=[
                    {"id": i, "position": [1, 1], "demands": ["A"]}
                    for i in _ids("T", limits.MAX_TARGETS + 1)
                ]
            ),
            ["scenario", "targets"],
        ),
        (
            lambda s: s.update(
                vehicles=[
                    {"id": i, "position": [1, 1], "capability": "A"}
                    for i in _ids("V", limits.MAX_VEHICLES + 1)
                ]
            ),
            ["scenario", "vehicles"],
        ),
        (
            lambda s: s.update(
                obstacles=[
                    {
                        "kind": "polygon",
                        "vertices": [
                            [
                                500 + 10 * __import__("math").cos(k / 200),
                                500 + 10 * __import__("math").sin(k / 200),
                            ]
                            for k in range(limits.MAX_POLYGON_VERTICES + 1)
                        ],
                    }
                ]
            ),
            ["scenario", "obstacles", 0, "polygon", "vertices"],
        ),
        (lambda s: s["grid"].update(cell_size=0.9), ["scenario", "grid", "cell_size"]),
        (_zigzags, ["scenario", "obstacles"]),
    ],
    ids=["targets", "vehicles", "polygon_vertices", "cells", "polygon_row_crossings"],
)
def test_schema_caps(client: TestClient, mutate: Any, loc: list) -> None:
    scenario = small_scenario()
    mutate(scenario)
    r = client.post("/v1/jobs", json={"scenario": scenario})
    assert r.status_code == 422, r.text
    locs = [e["loc"][1:] if e["loc"][0] == "body" else e["loc"] for e in r.json()["detail"]]
    assert loc in locs, locs


def test_caps_are_in_the_openapi_document(client: TestClient) -> None:
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    assert schemas["Scenario"]["properties"]["targets"]["maxItems"] == limits.MAX_TARGETS
    assert schemas["Scenario"]["properties"]["vehicles"]["maxItems"] == limits.MAX_VEHICLES
    assert schemas["PolygonObstacle"]["properties"]["vertices"]["maxItems"] == (
        limits.MAX_POLYGON_VERTICES
    )
    assert (
        f"{limits.MAX_POLYGON_ROW_CROSSINGS:,}"
        in schemas["Scenario"]["properties"]["obstacles"]["description"]
    )
    assert (
        str(Settings().max_body_bytes) in client.get("/openapi.json").json()["info"]["description"]
    )


def test_job_timeout_fails_the_job_with_a_reason(rq_settings: Any, redis_conn: Any) -> None:
    settings = rq_settings.model_copy(update={"job_timeout_s": 1})
    worker = start_worker(settings, "timeout-worker", DRIFTFLEET_JOB_TIMEOUT_S="1")
    try:
        with TestClient(create_app(settings)) as client:
            request = {
                "scenario": small_scenario(),
                "algorithm": "hgs",
                "options": {"time_limit": 5},
            }
            job_id = client.post("/v1/jobs", json=request).json()["id"]
            started = time.monotonic()
            status = wait_status(client, job_id, timeout=60)
            took = time.monotonic() - started
            assert status["status"] == "failed", status
            assert status["error"]["code"] == "timeout"
            assert "1 s" in status["error"]["message"]
            # Not retried: a retry would only time out again. One attempt, one result.
            from rq.job import Job
            from rq.serializers import JSONSerializer

            job = Job.fetch(job_id, connection=redis_conn, serializer=JSONSerializer)
            assert len(job.results()) == 1 and not job.retries_left, took
            r = client.get(f"/v1/jobs/{job_id}/result")
            assert r.status_code == 409 and r.json()["code"] == "timeout"
            # The API and the worker carry on.
            ok = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]
            assert wait_status(client, ok, timeout=30)["status"] == "succeeded"
    finally:
        stop(worker)


def test_embedded_job_timeout() -> None:
    with TestClient(create_app(Settings(redis_url=None, job_timeout_s=1))) as c:
        request = {"scenario": small_scenario(), "algorithm": "hgs", "options": {"time_limit": 3}}
        job_id = c.post("/v1/jobs", json=request).json()["id"]
        status = wait_status(c, job_id, timeout=30)
        assert status["status"] == "failed" and status["error"]["code"] == "timeout", status


def test_gzip_bodies(rq_settings: Any, redis_conn: Any) -> None:
    """gzip bodies are decoded; the limit applies to the decoded bytes; other encodings 415."""
    import gzip
    import json

    settings = rq_settings.model_copy(update={"max_body_bytes": 64 * 1024})
    json_gzip = {"content-type": "application/json", "content-encoding": "gzip"}
    with TestClient(create_app(settings)) as client:
        body = json.dumps({"scenario": matrix_scenario()}).encode()
        ok = client.post("/v1/jobs", content=gzip.compress(body), headers=json_gzip)
        assert ok.status_code == 202, ok.text
        # 1 MiB of spaces is ~1 kB gzipped: under the limit as sent, over it decoded.
        padded = body[:-1] + b" " * (1 << 20) + b"}"
        r = client.post("/v1/jobs", content=gzip.compress(padded), headers=json_gzip)
        assert r.status_code == 413 and str(64 * 1024) in r.json()["message"], r.text
        r = client.post("/v1/jobs", content=gzip.compress(body)[:-8], headers=json_gzip)
        assert r.status_code == 400 and "gzip" in r.json()["message"], r.text
        r = client.post("/v1/jobs", content=b"not gzip at all", headers=json_gzip)
        assert r.status_code == 400, r.text
        r = client.post(
            "/v1/jobs",
            content=body,
            headers={"content-type": "application/json", "content-encoding": "br"},
        )
        assert r.status_code == 415 and "br" in r.json()["message"], r.text
        assert redis_conn.llen(f"rq:queue:{settings.queue_name}") == 1  # only the first
