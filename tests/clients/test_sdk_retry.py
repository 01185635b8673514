"""Retry policy against real local servers: 503 / 429 with Retry-After, refused and dropped
connections, timeouts; and the policy's own arithmetic."""

from __future__ import annotations

import random
import time
from datetime import UTC, datetime, timedelta
from email.utils import format_datetime

import httpx
import pytest
from driftfleet_client import (
    APIConnectionError,
    APITimeoutError,
    AsyncDriftFleetClient,
    DriftFleetClient,
    RateLimitError,
    RetryPolicy,
    ServiceUnavailableError,
    parse_retry_after,
)

from tests.clients.servers import TINY_SCENARIO, DroppingServer, Reply, Scripted, status_body

JOB = ("GET", "/v1/jobs/j1")
SUBMIT = ("POST", "/v1/jobs")
OK_STATUS = Reply(200, status_body("running", 0.5))
ACCEPTED = Reply(202, {"id": "j1", "status": "queued"}, {"Location": "/v1/jobs/j1"})


def unavailable(retry_after: str | None = None) -> Reply:
    headers = {} if retry_after is None else {"Retry-After": retry_after}
    return Reply(503, {"detail": "job queue unavailable"}, headers)


def limited(retry_after: str = "0") -> Reply:
    return Reply(429, {"detail": "slow down"}, {"Retry-After": retry_after})


def test_503_then_200_is_retried_honouring_retry_after(
    scripted: Scripted, delays: list[float]
) -> None:
    scripted.on(*JOB, unavailable("1"), unavailable("0"), OK_STATUS)
    with DriftFleetClient(scripted.url, sleep=delays.append) as client:
        status = client.status("j1")
    assert status.progress == 0.5
    assert scripted.hits[JOB] == 3
    assert delays == [1.0, 0.0]


def test_429_on_submit_is_retried(scripted: Scripted, delays: list[float]) -> None:
    scripted.on(*SUBMIT, limited("1"), limited("0"), ACCEPTED)
    with DriftFleetClient(scripted.url, sleep=delays.append) as client:
        accepted = client.submit(TINY_SCENARIO)
    assert accepted.id == "j1"
    assert scripted.hits[SUBMIT] == 3
    assert delays == [1.0, 0.0]
    # Every attempt carried the same, complete body.
    assert all(seen.body["scenario"]["name"] == "tiny" for seen in scripted.seen)


def test_503_exhausting_retries_raises_service_unavailable(
    scripted: Scripted, delays: list[float]
) -> None:
    scripted.on(*JOB, unavailable("0"))
    with (
        DriftFleetClient(scripted.url, max_retries=2, sleep=delays.append) as client,
        pytest.raises(ServiceUnavailableError) as info,
    ):
        client.status("j1")
    assert scripted.hits[JOB] == 3  # the first attempt and two retries
    assert info.value.status_code == 503
    assert info.value.response.headers["Retry-After"] == "0"
    assert "job queue unavailable" in str(info.value)


def test_429_exhausting_retries_raises_rate_limit(scripted: Scripted, delays: list[float]) -> None:
    scripted.on(*SUBMIT, limited())
    with (
        DriftFleetClient(scripted.url, sleep=delays.append) as client,
        pytest.raises(RateLimitError),
    ):
        client.submit(TINY_SCENARIO)
    assert scripted.hits[SUBMIT] == 4  # the default max_retries is 3
    assert len(delays) == 3


def test_max_retries_zero_does_not_retry(scripted: Scripted, delays: list[float]) -> None:
    scripted.on(*JOB, unavailable("0"), OK_STATUS)
    with (
        DriftFleetClient(scripted.url, max_retries=0, sleep=delays.append) as client,
        pytest.raises(ServiceUnavailableError),
    ):
        client.status("j1")
    assert scripted.hits[JOB] == 1
    assert delays == []


def test_backoff_without_retry_after_is_exponential_jittered_and_seedable(
    scripted: Scripted,
) -> None:
    scripted.on(*JOB, unavailable(), unavailable(), unavailable(), OK_STATUS)
    policy = RetryPolicy(initial_delay=0.1, max_delay=0.3, jitter=0.25, seed=7)
    runs: list[list[float]] = []
    for _ in range(2):
        scripted.hits.clear()
        recorded: list[float] = []
        with DriftFleetClient(scripted.url, retry=policy, sleep=recorded.append) as client:
            client.status("j1")
        runs.append(recorded)
    assert runs[0] == runs[1]  # same seed, same delays
    for delay, full in zip(runs[0], [0.1, 0.2, 0.3], strict=True):
        assert 0.75 * full <= delay <= full


def test_retry_after_http_date_is_honoured(scripted: Scripted, delays: list[float]) -> None:
    when = format_datetime(datetime.now(UTC) + timedelta(seconds=30), usegmt=True)
    scripted.on(*JOB, unavailable(when), OK_STATUS)
    with DriftFleetClient(scripted.url, sleep=delays.append) as client:
        client.status("j1")
    assert len(delays) == 1
    assert 27 <= delays[0] <= 30


def test_long_retry_after_is_capped(scripted: Scripted, delays: list[float]) -> None:
    scripted.on(*JOB, unavailable("3600"), OK_STATUS)
    policy = RetryPolicy(max_retry_after=5.0)
    with DriftFleetClient(scripted.url, retry=policy, sleep=delays.append) as client:
        client.status("j1")
    assert delays == [5.0]


def test_connection_refused_raises_connection_error_after_retries(
    closed_port_url: str, delays: list[float]
) -> None:
    with (
        DriftFleetClient(closed_port_url, max_retries=2, sleep=delays.append) as client,
        pytest.raises(APIConnectionError) as info,
    ):
        client.status("j1")
    assert not isinstance(info.value, APITimeoutError)
    assert len(delays) == 2
    assert info.value.request.url.path == "/v1/jobs/j1"


def test_submit_is_retried_when_the_connection_was_never_made(
    closed_port_url: str, delays: list[float]
) -> None:
    with (
        DriftFleetClient(closed_port_url, max_retries=2, sleep=delays.append) as client,
        pytest.raises(APIConnectionError),
    ):
        client.submit(TINY_SCENARIO)
    assert len(delays) == 2


def test_submit_is_resent_with_one_idempotency_key(delays: list[float]) -> None:
    with DroppingServer() as server, DriftFleetClient(server.url, sleep=delays.append) as client:
        with pytest.raises(APIConnectionError):
            client.submit(TINY_SCENARIO)
        # The server may have seen the POST, but its Idempotency-Key makes a resend land on
        # the same job; every attempt of one call carries the same key.
        assert server.requests == 1 + 3 and len(delays) == 3
        assert len(set(server.idempotency_keys)) == 1 and server.idempotency_keys[0]
        with pytest.raises(APIConnectionError):
            client.submit(TINY_SCENARIO)
        assert len(set(server.idempotency_keys)) == 2  # another call, another key
        with pytest.raises(APIConnectionError):
            client.status("j1")
        # A GET is idempotent, so it is resent.
        assert server.requests == 4 + 4 + 4


def test_the_retry_policy_resends_only_what_cannot_duplicate_work() -> None:
    dropped = httpx.RemoteProtocolError("dropped")
    assert not RetryPolicy.should_retry_exception(dropped, "POST")
    assert RetryPolicy.should_retry_exception(dropped, "POST", keyed=True)
    assert RetryPolicy.should_retry_exception(dropped, "GET")


def test_read_timeout_raises_api_timeout_error(scripted: Scripted) -> None:
    scripted.on(*JOB, Reply(200, status_body("running", 0.5), delay_s=1.0))
    start = time.monotonic()
    with (
        DriftFleetClient(scripted.url, timeout=0.2, max_retries=0) as client,
        pytest.raises(APITimeoutError),
    ):
        client.status("j1")
    assert time.monotonic() - start < 1.5


@pytest.mark.anyio
async def test_async_503_then_200_is_retried(scripted: Scripted) -> None:
    scripted.on(*JOB, unavailable("1"), unavailable("0"), OK_STATUS)
    recorded: list[float] = []

    async def sleep(seconds: float) -> None:
        recorded.append(seconds)

    async with AsyncDriftFleetClient(scripted.url, sleep=sleep) as client:
        status = await client.status("j1")
    assert status.progress == 0.5
    assert scripted.hits[JOB] == 3
    assert recorded == [1.0, 0.0]


@pytest.mark.anyio
async def test_async_exhausted_retries_and_refused_connection(
    scripted: Scripted, closed_port_url: str
) -> None:
    recorded: list[float] = []

    async def sleep(seconds: float) -> None:
        recorded.append(seconds)

    scripted.on(*SUBMIT, limited())
    async with AsyncDriftFleetClient(scripted.url, max_retries=1, sleep=sleep) as client:
        with pytest.raises(RateLimitError):
            await client.submit(TINY_SCENARIO)
    async with AsyncDriftFleetClient(closed_port_url, max_retries=1, sleep=sleep) as client:
        with pytest.raises(APIConnectionError):
            await client.status("j1")
    # Retry-After 0 from the 429, then the default first backoff (0.5 s less up to 25 %).
    assert len(recorded) == 2
    assert recorded[0] == 0.0
    assert 0.375 <= recorded[1] <= 0.5


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("0", 0.0),
        ("2", 2.0),
        ("1.5", 1.5),
        ("-3", 0.0),
        ("", None),
        (None, None),
        ("soon", None),
        ("nan", None),
        ("Wed, 21 Oct 2015 07:28:00 GMT", 0.0),
    ],
)
def test_parse_retry_after(value: str | None, expected: float | None) -> None:
    assert parse_retry_after(value) == expected


def test_parse_retry_after_http_date_relative_to_now() -> None:
    now = datetime(2025, 1, 1, 12, 0, 0, tzinfo=UTC)
    assert parse_retry_after("Wed, 01 Jan 2025 12:00:09 GMT", now=now) == 9.0


def test_policy_backoff_is_capped_and_checks_itself() -> None:
    policy = RetryPolicy(initial_delay=1.0, max_delay=4.0, jitter=0.0)
    rng = random.Random(0)
    assert [policy.delay(n, rng) for n in range(5)] == [1.0, 2.0, 4.0, 4.0, 4.0]
    with pytest.raises(ValueError):
        RetryPolicy(max_retries=-1)
    with pytest.raises(ValueError):
        RetryPolicy(jitter=2.0)
