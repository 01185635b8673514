"""Request bodies, solve() with its progress bar, result formats, configuration, ownership of
the HTTP client, and the import rule."""

from __future__ import annotations

import io
import subprocess
import sys

import httpx
import pytest
from driftfleet.schemas import FeatureCollection, JobRequest, Scenario, Summary
from driftfleet_client import AsyncDriftFleetClient, DriftFleetClient, NotFoundError

from tests.clients.servers import FEATURES, SUMMARY, TINY_SCENARIO, Reply, Scripted, status_body

JOB = ("GET", "/v1/jobs/j1")
RESULT = ("GET", "/v1/jobs/j1/result")
SUBMIT = ("POST", "/v1/jobs")
ACCEPTED = Reply(202, {"id": "j1", "status": "queued"}, {"Location": "/v1/jobs/j1"})
PROGRESSING = (
    Reply(200, status_body("queued", 0.0)),
    Reply(200, status_body("running", 0.5)),
    Reply(200, status_body("succeeded", 1.0)),
)


def script_success(server: Scripted) -> None:
    server.on(*SUBMIT, ACCEPTED)
    server.on(*JOB, *PROGRESSING)
    server.on(*RESULT, Reply(200, FEATURES))


def test_clients_import_nothing_heavy() -> None:
    code = (
        "import sys, driftfleet_client\n"
        "heavy = {'numpy', 'scipy', 'fastapi', 'redis', 'rq', 'driftfleet'}\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_solve_drives_a_progress_bar(scripted: Scripted) -> None:
    script_success(scripted)
    bar = io.StringIO()
    with DriftFleetClient(scripted.url) as client:
        routes = client.solve(TINY_SCENARIO, poll_interval=0.01, progress_file=bar)
    assert isinstance(routes, FeatureCollection)
    assert routes.summary.routes == {"V1": ["T1", "T2"]}
    drawn = bar.getvalue()
    assert "job j1" in drawn
    assert "50/100" in drawn and "running" in drawn
    assert "100/100" in drawn and "succeeded" in drawn
    assert scripted.seen[-1].query == {"format": "geojson"}


def test_solve_without_progress_draws_nothing(
    scripted: Scripted, capsys: pytest.CaptureFixture[str]
) -> None:
    script_success(scripted)
    with DriftFleetClient(scripted.url) as client:
        client.solve(TINY_SCENARIO, progress=False, poll_interval=0.01)
    assert capsys.readouterr().err == ""


def test_wait_reports_every_status(scripted: Scripted) -> None:
    scripted.on(*JOB, *PROGRESSING)
    seen: list[float] = []
    with DriftFleetClient(scripted.url) as client:
        final = client.wait("j1", poll_interval=0.01, on_status=lambda s: seen.append(s.progress))
    assert final.status.value == "succeeded"
    assert seen == [0.0, 0.5, 1.0]


def test_wait_draws_progress_like_solve(
    scripted: Scripted, capsys: pytest.CaptureFixture[str]
) -> None:
    scripted.on(*JOB, *PROGRESSING)
    bar = io.StringIO()
    with DriftFleetClient(scripted.url) as client:
        client.wait("j1", poll_interval=0.01, progress_file=bar)
        drawn = bar.getvalue()
        assert "job j1" in drawn and "50/100" in drawn and "100/100" in drawn
        scripted.hits.clear()
        client.wait("j1", poll_interval=0.01, progress=False)
    assert capsys.readouterr().err == ""


@pytest.mark.anyio
async def test_async_wait_draws_progress(scripted: Scripted) -> None:
    scripted.on(*JOB, *PROGRESSING)
    bar = io.StringIO()
    async with AsyncDriftFleetClient(scripted.url) as client:
        await client.wait("j1", poll_interval=0.01, progress_file=bar)
    assert "50/100" in bar.getvalue() and "succeeded" in bar.getvalue()


def test_result_formats(scripted: Scripted) -> None:
    scripted.on(*RESULT, Reply(200, SUMMARY))
    with DriftFleetClient(scripted.url) as client:
        summary = client.result("j1", format="summary")
    assert isinstance(summary, Summary)
    assert summary.q == 1.0
    assert scripted.seen[-1].query == {"format": "summary"}


@pytest.mark.parametrize(
    "given",
    [
        pytest.param(TINY_SCENARIO, id="scenario-dict"),
        pytest.param(Scenario.model_validate(TINY_SCENARIO), id="scenario-model"),
        pytest.param({"scenario": TINY_SCENARIO, "algorithm": "ga", "seed": 5}, id="request-dict"),
        pytest.param(
            JobRequest.model_validate({"scenario": TINY_SCENARIO, "algorithm": "ga", "seed": 5}),
            id="request-model",
        ),
    ],
)
def test_submit_bodies(scripted: Scripted, given: object) -> None:
    scripted.on(*SUBMIT, ACCEPTED)
    with DriftFleetClient(scripted.url) as client:
        client.submit(given)  # type: ignore[arg-type]
        client.submit(given, algorithm="greedy", seed=9, options={"population": 20})  # type: ignore[arg-type]
    plain, overridden = (s.body for s in scripted.seen)
    # Whatever the input, the body is a valid JobRequest for the same scenario.
    assert JobRequest.model_validate(plain).scenario == Scenario.model_validate(TINY_SCENARIO)
    assert plain["algorithm"] in ("dtaa", "ga")
    assert plain["seed"] == (5 if plain["algorithm"] == "ga" else 0)
    assert (overridden["algorithm"], overridden["seed"], overridden["options"]) == (
        "greedy",
        9,
        {"population": 20},
    )


def test_submit_rejects_other_types() -> None:
    with DriftFleetClient("http://127.0.0.1:9") as client, pytest.raises(TypeError):
        client.submit(["not", "a", "scenario"])  # type: ignore[arg-type]


def test_job_ids_are_quoted_into_one_path_segment(scripted: Scripted) -> None:
    with DriftFleetClient(scripted.url, max_retries=0) as client, pytest.raises(NotFoundError):
        client.status("../health")
    assert scripted.seen[-1].path != "/v1/health"


def test_configuration_from_arguments_env_and_injected_client(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("DRIFTFLEET_BASE_URL", "http://env:1/")
    monkeypatch.delenv("DRIFTFLEET_API_KEY", raising=False)
    client = DriftFleetClient()
    assert (client.base_url, client.api_key, client.max_retries) == ("http://env:1", None, 3)
    injected = httpx.Client(base_url="http://injected:2")
    assert DriftFleetClient(http_client=injected).base_url == "http://injected:2"
    assert DriftFleetClient("http://explicit:3", http_client=injected).base_url == (
        "http://explicit:3"
    )
    assert DriftFleetClient(max_retries=5).max_retries == 5
    client.close()
    injected.close()


def test_context_manager_closes_only_owned_clients() -> None:
    injected = httpx.Client()
    with DriftFleetClient("http://127.0.0.1:9", http_client=injected):
        pass
    assert not injected.is_closed
    owned = DriftFleetClient("http://127.0.0.1:9")
    with owned:
        pass
    assert owned._client.is_closed
    injected.close()


@pytest.mark.anyio
async def test_async_solve_and_ownership(scripted: Scripted) -> None:
    script_success(scripted)
    scripted.on(*RESULT, Reply(200, FEATURES), Reply(200, SUMMARY))
    bar = io.StringIO()
    injected = httpx.AsyncClient()
    async with AsyncDriftFleetClient(scripted.url, http_client=injected) as client:
        routes = await client.solve(TINY_SCENARIO, poll_interval=0.01, progress_file=bar)
        summary = await client.result("j1", format="summary")
    assert routes.summary == summary
    assert "100/100" in bar.getvalue()
    assert not injected.is_closed
    await injected.aclose()
