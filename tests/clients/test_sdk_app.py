"""The SDK against the real driftfleet app (embedded queue): through FastAPI's TestClient
passed in as ``http_client``, and over a live uvicorn socket, sync and async."""

from __future__ import annotations

import copy
import io
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet_client import (
    AsyncDriftFleetClient,
    AuthenticationError,
    ConflictError,
    DriftFleetClient,
    JobFailedError,
    JobState,
    NotFoundError,
    PayloadTooLargeError,
    UnprocessableEntityError,
)
from driftfleet_client.models import TimeModel
from fastapi import FastAPI
from fastapi.testclient import TestClient

from tests.clients.servers import TINY_SCENARIO

POLL = 0.02
WAIT_S = 60.0
ROUTES = {"V1": ["T1", "T2"]}
# T1 -> T2 -> ... V1 at the origin reaches T1 in 10 s and T2 another 10 s later.
OBJECTIVE = 20.0


@pytest.fixture(autouse=True)
def _embedded(monkeypatch: pytest.MonkeyPatch) -> None:
    # The app must use its in-process queue and no keys, whatever the developer's shell says.
    for name in ("REDIS_URL", "DRIFTFLEET_REDIS_URL", "DRIFTFLEET_API_KEYS", "DRIFTFLEET_API_KEY"):
        monkeypatch.delenv(name, raising=False)


def app_with(**settings: Any) -> FastAPI:
    return create_app(Settings(**settings))


@pytest.fixture
def client() -> Iterator[DriftFleetClient]:
    with TestClient(app_with()) as test_client:
        yield DriftFleetClient(http_client=test_client, max_retries=0)


def unreachable_scenario() -> dict[str, Any]:
    scenario = copy.deepcopy(TINY_SCENARIO)
    times = scenario["cost_matrix"]["times"]
    times[2][0] = None  # V1 cannot get to T1 ...
    times[1][0] = None  # ... nor through T2
    return scenario


def test_solve_through_test_client(client: DriftFleetClient) -> None:
    bar = io.StringIO()
    routes = client.solve(TINY_SCENARIO, poll_interval=POLL, timeout=WAIT_S, progress_file=bar)
    assert routes.summary.routes == ROUTES
    assert routes.summary.objective == pytest.approx(OBJECTIVE)
    assert routes.summary.lower_bound <= routes.summary.objective
    lines = [f for f in routes.features if f.geometry.type == "LineString"]
    assert [f.properties["vehicle"] for f in lines] == ["V1"]
    assert "100/100" in bar.getvalue()


def test_submit_status_result_through_test_client(client: DriftFleetClient) -> None:
    accepted = client.submit(TINY_SCENARIO, algorithm="greedy", seed=3)
    final = client.wait(accepted.id, timeout=WAIT_S, poll_interval=POLL)
    assert (final.status.value, final.progress, final.error) == ("succeeded", 1.0, None)
    assert client.status(accepted.id) == final
    summary = client.result(accepted.id, format="summary")
    assert (summary.algorithm, summary.seed, summary.routes) == ("greedy", 3, ROUTES)
    assert client.result(accepted.id).summary == summary


def test_a_mission_in_time_parses_its_time_members(client: DriftFleetClient) -> None:
    # A tide along the way: the summary says the mission was planned in time, how, and that it
    # outlasts the current's last time (100 s; the route takes several hundred seconds).
    scenario = {
        "name": "in time",
        "region": {"x_min": 0, "y_min": 0, "x_max": 500, "y_max": 200},
        "grid": {"cell_size": 50},
        "field": {"kind": "uniform", "times": [0, 100], "velocity": [[0.5, 0], [-0.5, 0]]},
        "targets": [{"id": "T1", "position": [400, 100], "demands": ["A"]}],
        "vehicles": [{"id": "V1", "position": [50, 100], "capability": "A", "speed": 1.0}],
    }
    summary = client.solve(scenario, poll_interval=POLL, timeout=WAIT_S, progress=False).summary
    assert summary.time_dependent is True
    assert isinstance(summary.time_model, TimeModel)
    assert summary.time_model.departures >= 2
    assert summary.time_model.lines_computed + summary.time_model.lines_reused > 0
    assert 0 < summary.time_model.horizon_s <= 100
    assert summary.time_model.model_objective == pytest.approx(summary.objective, rel=0.05)
    assert len(summary.warnings) == 1 and "outlasts the current" in summary.warnings[0]
    frozen = client.solve(TINY_SCENARIO, poll_interval=POLL, timeout=WAIT_S, progress=False)
    assert frozen.summary.time_dependent is False and frozen.summary.time_model is None
    assert frozen.summary.warnings == []


def test_failed_job_raises_job_failed_with_path(client: DriftFleetClient) -> None:
    with pytest.raises(JobFailedError) as info:
        client.solve(unreachable_scenario(), progress=False, poll_interval=POLL, timeout=WAIT_S)
    assert info.value.code == "unreachable"
    assert info.value.path[:2] == ["scenario", "targets"]
    with pytest.raises(JobFailedError) as again:
        client.result(info.value.job_id)
    assert again.value.error == info.value.error


def test_unknown_job_raises_not_found(client: DriftFleetClient) -> None:
    with pytest.raises(NotFoundError):
        client.status("nope")
    with pytest.raises(NotFoundError):
        client.result("nope")


def test_invalid_scenario_raises_unprocessable_with_paths(client: DriftFleetClient) -> None:
    scenario = copy.deepcopy(TINY_SCENARIO)
    scenario["targets"][1]["id"] = "T1"
    with pytest.raises(UnprocessableEntityError) as info:
        client.submit(scenario)
    locs = [e["loc"] for e in info.value.errors]
    assert ["body", "scenario", "targets", 1, "id"] in locs


def test_health_through_test_client(client: DriftFleetClient) -> None:
    health = client.health()
    assert (health.status, health.queue, health.redis) == ("ok", "embedded", "not_configured")


def test_api_key(monkeypatch: pytest.MonkeyPatch) -> None:
    with TestClient(app_with(api_keys="s3cret")) as test_client:
        with pytest.raises(AuthenticationError):
            DriftFleetClient(http_client=test_client).submit(TINY_SCENARIO)
        with pytest.raises(AuthenticationError):
            DriftFleetClient(http_client=test_client, api_key="wrong").status("x")
        monkeypatch.setenv("DRIFTFLEET_API_KEY", "s3cret")
        routes = DriftFleetClient(http_client=test_client).solve(
            TINY_SCENARIO, progress=False, poll_interval=POLL, timeout=WAIT_S
        )
    assert routes.summary.routes == ROUTES


def test_body_too_large() -> None:
    with TestClient(app_with(max_body_bytes=64)) as test_client:
        client = DriftFleetClient(http_client=test_client)
        with pytest.raises(PayloadTooLargeError):
            client.submit(TINY_SCENARIO)


def test_solve_over_a_live_server(serve: Callable[[FastAPI], str]) -> None:
    with DriftFleetClient(serve(app_with())) as client:
        routes = client.solve(TINY_SCENARIO, progress=False, poll_interval=POLL, timeout=WAIT_S)
        assert routes.summary.routes == ROUTES
        assert client.health().status == "ok"


@pytest.mark.anyio
async def test_async_solve_over_a_live_server(serve: Callable[[FastAPI], str]) -> None:
    async with AsyncDriftFleetClient(serve(app_with())) as client:
        routes = await client.solve(
            TINY_SCENARIO, progress=False, poll_interval=POLL, timeout=WAIT_S
        )
        assert routes.summary.routes == ROUTES
        with pytest.raises(JobFailedError) as info:
            await client.solve(
                unreachable_scenario(), progress=False, poll_interval=POLL, timeout=WAIT_S
            )
        assert info.value.code == "unreachable"


def test_jobs_cancel_and_idempotent_submit(client: DriftFleetClient) -> None:
    first = client.submit(TINY_SCENARIO, idempotency_key="sdk-1")
    assert client.submit(TINY_SCENARIO, idempotency_key="sdk-1").id == first.id
    with pytest.raises(ConflictError) as info:
        client.submit(TINY_SCENARIO, seed=4, idempotency_key="sdk-1")
    assert info.value.code == "idempotency_key_reused"
    client.wait(first.id, poll_interval=POLL, timeout=WAIT_S)
    long = client.submit(TINY_SCENARIO, algorithm="ga", options={"generations": 10**6})
    canceled = client.cancel(long.id)
    assert canceled.status is JobState.canceled and canceled.error is not None
    with pytest.raises(JobFailedError) as failed:
        client.wait(long.id, poll_interval=POLL)
    assert failed.value.code == "canceled"
    with pytest.raises(JobFailedError):
        client.result(long.id)
    page = client.jobs(limit=1)
    assert [j.id for j in page.jobs] == [long.id] and page.next_cursor
    assert [j.id for j in client.jobs(cursor=page.next_cursor).jobs] == [first.id]
    with pytest.raises(ConflictError) as info:
        client.cancel(first.id)
    assert info.value.code == "already_finished"


@pytest.mark.anyio
async def test_async_jobs_and_cancel() -> None:
    import httpx

    app = app_with()
    async with (
        httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://app") as http,
        AsyncDriftFleetClient(http_client=http, max_retries=0) as client,
    ):
        job = await client.submit(TINY_SCENARIO, algorithm="ga", options={"generations": 10**6})
        assert (await client.cancel(job.id)).status is JobState.canceled
        assert [j.id for j in (await client.jobs()).jobs] == [job.id]
