"""A cancel sticks (issue 24, attack 3): small jobs submitted to a real `driftfleet serve` and
DELETEd 0-100 ms later, with idle real workers waiting for them, on RQ and on the embedded
executor. Before, 31 of 110 jobs answered ``canceled`` later ``succeeded`` and served a result
(their worker had already taken them off the queue); now none does."""

from __future__ import annotations

import random
import time
import uuid
from typing import Any

import httpx

from tests.conftest import small_scenario, start_worker, stop
from tests.helpers.processes import free_port, start_api
from tests.integration.test_rq_jobs import wait_for_workers
from tests.robustness.server import serve

ROUNDS = 40
"""Submit + DELETE pairs per backend: each takes ~0.1-0.3 s, so the loop is a few seconds."""


def race(client: httpx.Client) -> tuple[list[str], int]:
    """Submit and DELETE ROUNDS jobs; the ids answered canceled, and how many finished first."""
    rng = random.Random(0)
    canceled, finished_first = [], 0
    job = {"scenario": small_scenario(), "algorithm": "greedy", "seed": 0}
    for _ in range(ROUNDS):
        job_id = client.post("/v1/jobs", json=job).json()["id"]
        time.sleep(rng.uniform(0.0, 0.1))  # the window the attack used: 0-100 ms
        r = client.delete(f"/v1/jobs/{job_id}")
        if r.status_code == 409:  # it had already succeeded: a fair answer
            finished_first += 1
            continue
        assert r.status_code == 200 and r.json()["status"] == "canceled", r.text
        canceled.append(job_id)
    return canceled, finished_first


def settle_and_check(client: httpx.Client, canceled: list[str]) -> None:
    """Once every job had time to run (a small greedy job takes well under a second; 3 s
    covers a busy box), none of the canceled ones reads other than canceled or serves a
    result."""
    time.sleep(3)
    for job_id in canceled:
        status = client.get(f"/v1/jobs/{job_id}").json()
        assert status["status"] == "canceled", status
        result = client.get(f"/v1/jobs/{job_id}/result")
        assert result.status_code == 409 and result.json()["code"] == "canceled", result.text


def test_cancel_sticks_on_rq(rq_settings: Any, redis_conn: Any) -> None:
    workers = [start_worker(rq_settings, f"race-{uuid.uuid4().hex[:6]}") for _ in range(2)]
    try:
        wait_for_workers(rq_settings, redis_conn, 2)
        with (
            serve(rq_settings) as (url, _),
            httpx.Client(base_url=url, timeout=30) as client,
        ):
            canceled, finished_first = race(client)
            settle_and_check(client, canceled)
            started = sum(
                1
                for job_id in canceled
                if redis_conn.hget(f"rq:job:{job_id}", "status") in (b"finished", b"started")
            )
            print(
                f"\nRQ: {len(canceled)} canceled ({started} had reached a worker), "
                f"{finished_first} finished first; none succeeded after its cancel"
            )
            assert canceled, "no DELETE came in time to cancel"
    finally:
        for worker in workers:
            stop(worker)


def test_cancel_sticks_embedded() -> None:
    port = free_port()
    with start_api(port), httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as c:
        canceled, finished_first = race(c)
        settle_and_check(c, canceled)
        print(f"\nembedded: {len(canceled)} canceled, {finished_first} finished first")
        assert canceled
