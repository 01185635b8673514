"""Hostile job requests against a real `driftfleet serve` (issue 24, attacks 7 and 9): JSON
nested 5000 deep (inline and in the validation processes), and key B probing A's job ids by
timing. Plus the embedded executor's memory bound."""

from __future__ import annotations

import statistics
import time
from typing import Any

import httpx
import pytest

from tests.conftest import TEST_REDIS_URL, small_scenario
from tests.robustness.server import serve

KEYS = "key-alpha,key-bravo"


@pytest.fixture(scope="module")
def server() -> Any:
    from driftfleet.service.settings import Settings

    settings = Settings(redis_url=TEST_REDIS_URL, queue_name="hostile-requests")
    with serve(settings, DRIFTFLEET_API_KEYS=KEYS) as (url, process):
        yield url, process


@pytest.mark.parametrize("padding", [0, 300_000], ids=["inline", "validation-process"])
def test_deep_nesting_is_a_422(server: Any, padding: int) -> None:
    """5000 nested arrays: 422 ErrorResponse (before: RecursionError, 500). Padded past 256
    KiB the body is validated in a validation process, which answers the same."""
    url, process = server
    body = b'{"scenario": ' + b"[" * 5000 + b"]" * 5000 + b" " * padding + b"}"
    r = httpx.post(
        f"{url}/v1/jobs",
        content=body,
        headers={"Content-Type": "application/json", "X-API-Key": "key-alpha"},
        timeout=30,
    )
    assert r.status_code == 422, r.text
    error = r.json()
    assert error["code"] == "invalid_input" and error["detail"][0]["type"] == "json_too_deep"
    assert process.poll() is None


def test_another_keys_job_and_a_missing_one_take_the_same_time(server: Any) -> None:
    """Key B GETs A's job id and a missing id, interleaved: the owner is checked (one ZSCORE)
    before the job is read, so the medians agree (before: 6.8 vs 5.5 ms, and A's id was the
    slower in 357 of 400 pairs)."""
    url, _ = server
    # A larger job body (a 201 x 201 sampled field, ~350 kB) makes reading the job (what used
    # to happen first) cost more.
    rows = [[0.123456] * 201 for _ in range(201)]
    scenario = small_scenario(
        field={"kind": "grid", "origin": [0, 0], "spacing": 5, "u": rows, "v": rows}
    )
    with httpx.Client(base_url=url, timeout=30) as client:
        job = client.post(
            "/v1/jobs",
            json={"scenario": scenario, "algorithm": "greedy"},
            headers={"X-API-Key": "key-alpha"},
        )
        assert job.status_code == 202, job.text
        theirs, missing = job.json()["id"], "f" * 32
        b = {"X-API-Key": "key-bravo"}
        for _ in range(20):  # warm the connection and the server's caches
            client.get(f"/v1/jobs/{theirs}", headers=b)
        pairs = []
        for _ in range(200):  # ~2 ms a request: under a second each way
            times = []
            for job_id in (theirs, missing):
                started = time.perf_counter()
                r = client.get(f"/v1/jobs/{job_id}", headers=b)
                times.append(time.perf_counter() - started)
                assert r.status_code == 404 and r.json()["code"] == "job_not_found"
            pairs.append(times)
    theirs_ms = statistics.median(p[0] for p in pairs) * 1000
    missing_ms = statistics.median(p[1] for p in pairs) * 1000
    slower = sum(1 for p in pairs if p[0] > p[1])
    print(
        f"\nkey B: A's job {theirs_ms:.2f} ms, missing {missing_ms:.2f} ms (medians); "
        f"A's slower in {slower}/{len(pairs)} pairs"
    )
    # Within 10 % (plus 0.2 ms): a shared CI machine's noise, far below the job read's cost.
    assert abs(theirs_ms - missing_ms) < 0.1 * min(theirs_ms, missing_ms) + 0.2
    assert slower < 0.7 * len(pairs), slower


def test_embedded_executor_memory_is_bounded() -> None:
    """The embedded executor forgets its oldest finished jobs once their requests' text
    passes DRIFTFLEET_EMBEDDED_MAX_REQUEST_BYTES (here 1 MB, 20 jobs of 200 kB)."""
    from driftfleet.service.backends import EmbeddedBackend
    from driftfleet.service.settings import Settings

    backend = EmbeddedBackend(Settings(embedded_max_request_bytes=1_000_000))
    try:
        ids = []
        for i in range(20):
            scenario = small_scenario()
            scenario["name"] = str(i) * 200_000
            ids.append(backend.submit({"scenario": scenario, "algorithm": "greedy"}, None)[0])
            deadline = time.monotonic() + 30  # a greedy job on the small scenario: < 1 s
            while backend.get(ids[-1]).status not in ("succeeded", "failed"):  # type: ignore[union-attr]
                assert time.monotonic() < deadline
                time.sleep(0.01)
        assert backend.request_bytes <= 1_000_000 + 210_000
        assert backend.get(ids[0]) is None and backend.get(ids[-1]) is not None
    finally:
        backend.close()
