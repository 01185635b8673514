"""Answers mapped to the typed exception tree, against a real scripted server."""

from __future__ import annotations

import pytest
from driftfleet_client import (
    APIError,
    APIResponseValidationError,
    APIStatusError,
    AuthenticationError,
    BadRequestError,
    ConflictError,
    DriftFleetClient,
    DriftFleetError,
    InternalServerError,
    JobFailedError,
    JobTimeoutError,
    NotFoundError,
    PayloadTooLargeError,
    ServiceUnavailableError,
    UnprocessableEntityError,
)

from tests.clients.servers import FEATURES, TINY_SCENARIO, Reply, Scripted, status_body

JOB = ("GET", "/v1/jobs/j1")
RESULT = ("GET", "/v1/jobs/j1/result")
SUBMIT = ("POST", "/v1/jobs")
UNREACHABLE = {
    "code": "unreachable",
    "message": "T2 cannot be reached",
    "path": ["scenario", "targets", 1, "position"],
}


def client_for(server: Scripted, **kwargs: object) -> DriftFleetClient:
    return DriftFleetClient(server.url, max_retries=0, **kwargs)  # type: ignore[arg-type]


def test_404_raises_not_found(scripted: Scripted) -> None:
    scripted.on(*JOB, Reply(404, {"detail": "no job 'j1'"}))
    with client_for(scripted) as client, pytest.raises(NotFoundError) as info:
        client.status("j1")
    assert info.value.status_code == 404
    assert info.value.body == {"detail": "no job 'j1'"}
    assert "no job 'j1'" in info.value.message
    assert isinstance(info.value, APIStatusError | APIError | DriftFleetError)


def test_422_parses_the_errors_list(scripted: Scripted) -> None:
    detail = [
        {
            "loc": ["body", "scenario", "targets", 1, "position"],
            "msg": "outside the region",
            "type": "outside_region",
        },
        {"loc": ["body", "seed"], "msg": "must be >= 0", "type": "greater_than_equal"},
    ]
    message = "scenario.targets.1.position: outside the region; seed: must be >= 0"
    scripted.on(
        *SUBMIT,
        Reply(
            422,
            {
                "code": "invalid_input",
                "message": message,
                "path": ["scenario", "targets", 1, "position"],
                "detail": detail,
            },
        ),
    )
    with client_for(scripted) as client, pytest.raises(UnprocessableEntityError) as info:
        client.submit(TINY_SCENARIO)
    assert info.value.errors == detail
    assert info.value.code == "invalid_input"
    assert info.value.path == ["scenario", "targets", 1, "position"]
    assert f"invalid_input: {message}" in str(info.value)


def test_401_raises_authentication_error_and_the_key_is_sent(
    scripted: Scripted, monkeypatch: pytest.MonkeyPatch
) -> None:
    scripted.on(*JOB, Reply(401, {"detail": "invalid API key"}))
    monkeypatch.setenv("DRIFTFLEET_API_KEY", "from-env")
    with client_for(scripted) as client, pytest.raises(AuthenticationError):
        client.status("j1")
    with client_for(scripted, api_key="explicit") as client, pytest.raises(AuthenticationError):
        client.status("j1")
    assert [s.headers.get("x-api-key") for s in scripted.seen] == ["from-env", "explicit"]


@pytest.mark.parametrize(
    ("status", "error"),
    [
        (400, BadRequestError),
        (413, PayloadTooLargeError),
        (500, InternalServerError),
        (502, InternalServerError),
        (503, ServiceUnavailableError),
        (418, APIStatusError),
    ],
)
def test_statuses_map_to_their_classes(
    scripted: Scripted, status: int, error: type[APIStatusError]
) -> None:
    scripted.on(*JOB, Reply(status, {"detail": "nope"}))
    with client_for(scripted) as client, pytest.raises(error) as info:
        client.status("j1")
    assert type(info.value) is error
    assert info.value.status_code == status


def test_503_is_a_server_error() -> None:
    assert issubclass(ServiceUnavailableError, InternalServerError)


def test_result_not_ready_raises_conflict_with_code(scripted: Scripted) -> None:
    scripted.on(
        *RESULT,
        Reply(
            409,
            {
                "code": "not_ready",
                "message": "job 'j1' is running",
                "path": [],
                "job_status": "running",
            },
        ),
    )
    with client_for(scripted) as client, pytest.raises(ConflictError) as info:
        client.result("j1")
    assert info.value.code == "not_ready"
    assert info.value.error is not None and info.value.error.job_status == "running"
    assert "job 'j1' is running" in str(info.value)


def test_result_of_a_failed_job_raises_job_failed(scripted: Scripted) -> None:
    scripted.on(*RESULT, Reply(409, {**UNREACHABLE, "job_status": "failed"}))
    with client_for(scripted) as client, pytest.raises(JobFailedError) as info:
        client.result("j1")
    assert info.value.error.code == "unreachable"
    assert info.value.path == ["scenario", "targets", 1, "position"]
    assert isinstance(info.value.__cause__, ConflictError)


def test_wait_and_solve_raise_job_failed_with_error_info(scripted: Scripted) -> None:
    scripted.on(*SUBMIT, Reply(202, {"id": "j1", "status": "queued"}))
    scripted.on(
        *JOB,
        Reply(200, status_body("running", 0.2)),
        Reply(200, status_body("failed", 1.0, UNREACHABLE)),
    )
    with client_for(scripted) as client:
        with pytest.raises(JobFailedError) as info:
            client.wait("j1", poll_interval=0.01)
        assert (info.value.code, info.value.error.message) == (
            "unreachable",
            "T2 cannot be reached",
        )
        assert "scenario.targets.1.position" in str(info.value)
        with pytest.raises(JobFailedError) as info:
            client.solve(TINY_SCENARIO, progress=False, poll_interval=0.01)
        assert info.value.job_id == "j1"
    assert scripted.hits[RESULT] == 0


def test_wait_times_out(scripted: Scripted) -> None:
    scripted.on(*JOB, Reply(200, status_body("running", 0.3)))
    with client_for(scripted) as client, pytest.raises(JobTimeoutError) as info:
        client.wait("j1", timeout=0.2, poll_interval=0.05)
    assert isinstance(info.value, TimeoutError)
    assert info.value.last_status is not None
    assert info.value.last_status.progress == 0.3


def test_a_2xx_breaking_the_schema_raises_response_validation(scripted: Scripted) -> None:
    scripted.on(*JOB, Reply(200, {"id": "j1", "status": "exploded", "progress": 2}))
    with client_for(scripted) as client, pytest.raises(APIResponseValidationError) as info:
        client.status("j1")
    assert info.value.status_code == 200


def test_fields_added_by_a_newer_service_are_tolerated(scripted: Scripted) -> None:
    body = {**status_body("running", 0.5), "eta_s": 12.0}
    scripted.on(*JOB, Reply(200, body))
    scripted.on(*RESULT, Reply(200, {**FEATURES, "bbox": [0, 0, 20, 0]}))
    with client_for(scripted) as client:
        assert client.status("j1").progress == 0.5
        assert client.result("j1").summary.objective == 30.0


def test_degraded_health_is_returned_not_raised(scripted: Scripted) -> None:
    body = {"status": "degraded", "queue": "rq", "redis": "unreachable", "version": "0.1.0"}
    scripted.on("GET", "/v1/health", Reply(503, body, {"Retry-After": "5"}))
    with DriftFleetClient(scripted.url) as client:
        health = client.health()
    assert (health.status, health.redis) == ("degraded", "unreachable")
    assert scripted.hits[("GET", "/v1/health")] == 1


def test_bad_result_format_is_rejected_before_sending(scripted: Scripted) -> None:
    with client_for(scripted) as client, pytest.raises(ValueError):
        client.result("j1", format="csv")  # type: ignore[call-overload]
    assert scripted.seen == []
