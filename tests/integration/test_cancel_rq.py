"""Idempotency-Key, listing and canceling on the RQ backend: real Redis, a real worker process
whose forked work-horse must really be stopped."""

from __future__ import annotations

import threading
import time
from typing import Any

from driftfleet.service.app import create_app
from fastapi.testclient import TestClient
from rq import Queue
from rq.job import Job
from rq.job import JobStatus as RQStatus
from rq.serializers import JSONSerializer

from tests.conftest import small_scenario, wait_status
from tests.integration.test_rq_jobs import wait_for_workers

LONG = {"algorithm": "ga", "options": {"generations": 10**6, "population": 50}}
"""A GA run of minutes: long enough to be caught running and canceled."""


def _post(client: TestClient, key: str | None = None, **body: Any) -> Any:
    headers = {"Idempotency-Key": key} if key else {}
    return client.post("/v1/jobs", json={"scenario": small_scenario(), **body}, headers=headers)


def test_idempotency_and_listing_on_redis(rq_settings: Any, redis_conn: Any) -> None:
    with TestClient(create_app(rq_settings)) as client:
        first = _post(client, "k-1")
        assert first.status_code == 202
        assert _post(client, "k-1").json()["id"] == first.json()["id"]
        other = _post(client, "k-1", seed=3)
        assert other.status_code == 409 and other.json()["code"] == "idempotency_key_reused"

        # Concurrent retries with one key still make one job (WATCH on the key).
        ids: list[str] = []
        threads = [
            threading.Thread(target=lambda: ids.append(_post(client, "k-2").json()["id"]))
            for _ in range(6)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(set(ids)) == 1

        more = [_post(client).json()["id"] for _ in range(3)]
        expected = [*more[::-1], ids[0], first.json()["id"]]
        seen, cursor = [], None
        while True:
            page = client.get(
                "/v1/jobs", params={"limit": 2, **({"cursor": cursor} if cursor else {})}
            ).json()
            seen += [j["id"] for j in page["jobs"]]
            assert all(j["status"] == "queued" for j in page["jobs"])
            cursor = page["next_cursor"]
            if cursor is None:
                break
        assert seen == expected
        queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
        assert queue.count == len(expected)

        # An expired job drops out of the list.
        redis_conn.delete(Job.key_for(more[0]))
        assert more[0] not in [j["id"] for j in client.get("/v1/jobs").json()["jobs"]]


def test_cancel_queued_job_leaves_the_queue(rq_settings: Any, redis_conn: Any) -> None:
    with TestClient(create_app(rq_settings)) as client:
        job_id = _post(client).json()["id"]
        r = client.delete(f"/v1/jobs/{job_id}")
        assert r.status_code == 200 and r.json()["status"] == "canceled", r.text
        assert client.get(f"/v1/jobs/{job_id}").json()["status"] == "canceled"
        queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
        assert queue.count == 0
        assert client.get(f"/v1/jobs/{job_id}/result").json()["code"] == "canceled"


def test_cancel_running_job_stops_the_work_horse(
    rq_settings: Any, redis_conn: Any, worker: Any
) -> None:
    wait_for_workers(rq_settings, redis_conn, 1)
    with TestClient(create_app(rq_settings)) as client:
        job_id = _post(client, **LONG).json()["id"]
        deadline = time.monotonic() + 60
        while client.get(f"/v1/jobs/{job_id}").json()["status"] != "running":
            assert time.monotonic() < deadline, "the job did not start"
            time.sleep(0.05)
        asked = time.monotonic()
        r = client.delete(f"/v1/jobs/{job_id}")
        assert r.status_code == 200 and r.json()["status"] == "canceled", r.text
        assert time.monotonic() - asked < 3
        job = Job.fetch(job_id, connection=redis_conn, serializer=JSONSerializer)
        assert job.get_status() == RQStatus.STOPPED  # the worker killed the work-horse
        # The one worker is free again: the next job runs at once, not after the GA.
        after = _post(client, algorithm="greedy").json()["id"]
        assert wait_status(client, after, timeout=30)["status"] == "succeeded"
        assert client.get(f"/v1/jobs/{job_id}").json()["status"] == "canceled"
        assert worker.poll() is None  # the worker itself lives on
