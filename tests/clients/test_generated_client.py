"""A client generated from /openapi.json by openapi-python-client works against the real app,
errors included: the document is what generators see, so it must be complete and exact.

The generator must report no warning; the generated client runs with
``raise_on_unexpected_status=True``, so an answer whose status the document does not declare
fails the test, and every error body must parse as the declared ErrorResponse.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings

from tests.clients.servers import LiveServer
from tests.conftest import small_scenario

PACKAGE = "driftfleet_generated_client"


@pytest.fixture(scope="module")
def server() -> Iterator[LiveServer]:
    live = LiveServer(create_app(Settings(redis_url=None))).start()
    yield live
    live.stop()


def generate(document: dict[str, Any], root: Path) -> None:
    """Run openapi-python-client on ``document``: it must succeed without a single warning."""
    path = root / "openapi.json"
    path.write_text(json.dumps(document))
    tools = str(Path(sys.executable).parent)  # openapi-python-client and the ruff it runs
    run = subprocess.run(
        [
            os.path.join(tools, "openapi-python-client"),
            "generate",
            "--path",
            str(path),
            "--meta",
            "none",
            "--output-path",
            str(root / PACKAGE),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PATH": tools + os.pathsep + os.environ.get("PATH", "")},
    )
    output = run.stdout + run.stderr
    assert run.returncode == 0, output
    assert "warning" not in output.lower(), output


@pytest.fixture(scope="module")
def generated(server: LiveServer, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    """Generate the client from the served document and import it."""
    import httpx

    root = tmp_path_factory.mktemp("generated")
    generate(httpx.get(f"{server.url}/openapi.json").json(), root)
    sys.path.insert(0, str(root))
    try:
        yield importlib.import_module(PACKAGE)
    finally:
        sys.path.remove(str(root))
        for name in [m for m in sys.modules if m.split(".")[0] == PACKAGE]:
            del sys.modules[name]


def _module(name: str) -> ModuleType:
    return importlib.import_module(f"{PACKAGE}.{name}")


@pytest.fixture
def client(generated: Any, server: LiveServer) -> Iterator[Any]:
    with generated.Client(base_url=server.url, raise_on_unexpected_status=True) as c:
        yield c


def _request(scenario: dict[str, Any], **extra: Any) -> Any:
    return _module("models").JobRequest.from_dict({"scenario": scenario, **extra})


def _wait(client: Any, job_id: str) -> Any:
    get_job = _module("api.jobs.get_job")
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        status = get_job.sync(job_id=job_id, client=client)
        if status.status.value in ("succeeded", "failed", "canceled"):
            return status
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish")


def test_round_trip_with_typed_results(client: Any) -> None:
    models = _module("models")
    submit = _module("api.jobs.submit_job")
    get_job_result = _module("api.jobs.get_job_result")
    list_jobs = _module("api.jobs.list_jobs")

    answer = submit.sync_detailed(client=client, body=_request(small_scenario()))
    assert answer.status_code == 202 and isinstance(answer.parsed, models.JobAccepted)
    job_id = answer.parsed.id
    assert answer.headers["location"] == f"/v1/jobs/{job_id}"
    assert _wait(client, job_id).status == models.JobState.SUCCEEDED

    fc = get_job_result.sync(job_id=job_id, client=client)
    assert isinstance(fc, models.FeatureCollection)
    kinds = {type(f.properties).__name__ for f in fc.features}
    assert kinds <= {
        "RouteProperties",
        "IdleVehicleProperties",
        "TargetProperties",
        "ObstacleProperties",
    }
    assert "TargetProperties" in kinds and "RouteProperties" in kinds
    route = next(f for f in fc.features if isinstance(f.properties, models.RouteProperties))
    assert isinstance(route.geometry, models.LineString)
    assert len(route.properties.eta) == len(route.geometry.coordinates)
    assert fc.summary.objective > 0

    summary = get_job_result.sync(job_id=job_id, client=client, output=models.ResultFormat.SUMMARY)
    assert isinstance(summary, models.Summary) and summary.objective == fc.summary.objective

    page = list_jobs.sync(client=client, limit=5)
    assert isinstance(page, models.JobList) and job_id in [j.id for j in page.jobs]


def test_downloads_geojson_summary_gpx_and_qgc_plans(client: Any) -> None:
    from tests.export_checks import assert_valid_gpx, assert_valid_qgc_plan

    models = _module("models")
    submit = _module("api.jobs.submit_job")
    get_job_result = _module("api.jobs.get_job_result")
    get_job_gpx = _module("api.jobs.get_job_gpx")

    scenario = small_scenario(origin=[4.3, 43.2])
    scenario["vehicles"][0]["platform"] = "underwater"
    job_id = submit.sync(client=client, body=_request(scenario)).id
    assert _wait(client, job_id).status == models.JobState.SUCCEEDED

    geojson = get_job_result.sync_detailed(job_id=job_id, client=client)
    assert isinstance(geojson.parsed, models.FeatureCollection)
    assert geojson.headers["content-type"] == "application/geo+json"
    assert geojson.headers["content-disposition"] == f'attachment; filename="{job_id}.geojson"'
    roles = {f.properties.role for f in geojson.parsed.features}
    assert roles >= {"route", "target", "obstacle"}
    obstacle = next(f for f in geojson.parsed.features if f.properties.role == "obstacle")
    assert isinstance(obstacle.geometry, models.Polygon)

    summary = get_job_result.sync_detailed(
        job_id=job_id, client=client, output=models.ResultFormat.SUMMARY
    )
    assert isinstance(summary.parsed, models.Summary)
    assert summary.headers["content-disposition"].endswith(f'filename="{job_id}-summary.json"')

    gpx = get_job_gpx.sync_detailed(job_id=job_id, client=client)
    assert gpx.status_code == 200 and isinstance(gpx.parsed, str)
    assert gpx.headers["content-disposition"] == f'attachment; filename="{job_id}.gpx"'
    assert_valid_gpx(gpx.parsed)

    vehicle = next(v for v, targets in geojson.parsed.summary.routes.to_dict().items() if targets)
    plan = get_job_result.sync_detailed(
        job_id=job_id,
        client=client,
        output=models.ResultFormat.QGC,
        vehicle=vehicle,
        firmware=models.GetJobResultFirmware.PX4,
    )
    assert isinstance(plan.parsed, models.QGCPlan)
    assert plan.headers["content-disposition"].endswith(f'filename="{job_id}-{vehicle}.plan"')
    assert_valid_qgc_plan(json.loads(plan.content))
    assert plan.parsed.mission.firmware_type == 12


def test_a_mission_in_time_has_typed_time_members(client: Any) -> None:
    models = _module("models")
    submit = _module("api.jobs.submit_job")
    get_job_result = _module("api.jobs.get_job_result")

    scenario = small_scenario()
    scenario["field"] = {
        "kind": "uniform",
        "times": [0, 300],
        "velocity": [[0.2, 0.0], [-0.2, 0.1]],
    }
    job_id = submit.sync(client=client, body=_request(scenario, algorithm="greedy")).id
    assert _wait(client, job_id).status == models.JobState.SUCCEEDED
    summary = get_job_result.sync(job_id=job_id, client=client, output=models.ResultFormat.SUMMARY)
    assert isinstance(summary, models.Summary)
    assert summary.time_dependent is True
    assert isinstance(summary.time_model, models.TimeModel)
    assert summary.time_model.departures >= 2 and summary.time_model.horizon_s <= 300
    assert summary.time_model.model_objective > 0
    assert [isinstance(w, str) for w in summary.warnings] == [True]  # it outlasts 300 s


def test_error_bodies_parse_as_error_response(client: Any) -> None:
    models = _module("models")
    submit = _module("api.jobs.submit_job")
    get_job = _module("api.jobs.get_job")
    cancel_job = _module("api.jobs.cancel_job")

    missing = get_job.sync_detailed(job_id="no-such-job", client=client)
    assert missing.status_code == 404 and isinstance(missing.parsed, models.ErrorResponse)
    assert missing.parsed.code == "job_not_found" and "'no-such-job'" in missing.parsed.message

    bad = small_scenario()
    bad["vehicles"][0]["speed"] = 0
    invalid = submit.sync_detailed(client=client, body=_request(bad))
    assert invalid.status_code == 422 and isinstance(invalid.parsed, models.ErrorResponse)
    assert invalid.parsed.code == "invalid_input"
    assert invalid.parsed.path == ["scenario", "vehicles", 0, "speed"]
    assert invalid.parsed.detail[0].loc == ["body", "scenario", "vehicles", 0, "speed"]

    first = submit.sync_detailed(
        client=client, body=_request(small_scenario()), idempotency_key="generated-1"
    )
    assert first.status_code == 202
    again = submit.sync_detailed(
        client=client, body=_request(small_scenario()), idempotency_key="generated-1"
    )
    assert again.status_code == 202 and again.parsed.id == first.parsed.id
    other = submit.sync_detailed(
        client=client, body=_request(small_scenario(), seed=5), idempotency_key="generated-1"
    )
    assert other.status_code == 409 and isinstance(other.parsed, models.ErrorResponse)
    assert other.parsed.code == "idempotency_key_reused"

    assert _wait(client, first.parsed.id).status == models.JobState.SUCCEEDED
    finished = cancel_job.sync_detailed(job_id=first.parsed.id, client=client)
    assert finished.status_code == 409 and finished.parsed.code == "already_finished"
    assert finished.parsed.job_status == models.JobState.SUCCEEDED


def test_the_keyed_document_generates_without_warnings(tmp_path: Path) -> None:
    from fastapi.testclient import TestClient

    keyed = create_app(Settings(redis_url="redis://127.0.0.1:1/0", api_keys="k"))
    document = TestClient(keyed).get("/openapi.json").json()
    assert "401" in document["paths"]["/v1/jobs"]["get"]["responses"]
    generate(document, tmp_path)
    source = (tmp_path / PACKAGE / "api" / "jobs" / "cancel_job.py").read_text()
    assert "ErrorResponse" in source and "409" in source
