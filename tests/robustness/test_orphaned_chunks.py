"""Orphaned fan-out chunks with real workers: when a parent job's worker is SIGKILLed (no
retry left), its queued chunk jobs are skipped and removed by the next worker at once, plan
nothing, and the job behind them waits for one quick skip instead of every orphan's work."""

from __future__ import annotations

import time
from typing import Any

from fastapi.testclient import TestClient
from rq.job import Job
from rq.serializers import JSONSerializer

from driftfleet.service.app import create_app
from tests.conftest import matrix_scenario, small_scenario, wait_status
from tests.robustness.conftest import kill_session, spawn_worker, stop_session
from tests.robustness.test_worker_death import wait_registered, wait_started

FAST_REAPING = {"DRIFTFLEET_WORKER_MONITOR_INTERVAL_S": "1", "DRIFTFLEET_HEARTBEAT_GRACE_S": "1"}
"""A dead worker's job counts as abandoned ~2 s after its last heartbeat (default ~20 s)."""
SKIP_BOUND_S = 3.0
"""From the second worker's start to the small job's end: a fork for the first orphan (which
drops the others) plus the small job. Planning the orphans would take several seconds each."""


def slow_fanout_request() -> dict[str, Any]:
    """14 targets on 250,000 cells: chunks of 2 targets take seconds each."""
    scenario = small_scenario()
    scenario["grid"] = {"cell_size": 2, "stencil": 16}
    for v in scenario["vehicles"]:
        v["speed"] = 1.0
    scenario["targets"] += [{"id": f"X{i}", "position": [100 + 80 * i, 900 - 70 * i],
                             "demands": ["A"]} for i in range(10)]
    return {"scenario": scenario, "algorithm": "greedy"}


def test_dead_parents_chunks_are_skipped(rq_settings: Any, redis_conn: Any) -> None:
    settings = rq_settings.model_copy(update={
        "retry_max": 0, "fanout_min_cells": 1000, "fanout_chunk_targets": 2})
    queue_key = f"rq:queue:{settings.queue_name}"
    first = spawn_worker(settings, "orphan-a", **FAST_REAPING)
    second = None
    try:
        with TestClient(create_app(settings)) as client:
            parent = client.post("/v1/jobs", json=slow_fanout_request()).json()["id"]
            wait_started(parent, redis_conn)
            deadline = time.monotonic() + 60
            while redis_conn.llen(queue_key) < 6:  # the parent enqueued its 6 other chunks
                assert time.monotonic() < deadline, "no chunks enqueued"
                time.sleep(0.05)
            chunk_ids = [c.decode() for c in redis_conn.lrange(queue_key, 0, -1)]
            assert all(c.startswith(f"{parent}-chunk-") for c in chunk_ids), chunk_ids
            kill_session(first)  # mid-way through the parent's own first chunk
            status = wait_status(client, parent, timeout=30)
            assert status["status"] == "failed" and status["error"]["code"] == "worker_died"
            assert redis_conn.llen(queue_key) == 6  # orphans at the front of the queue
            cached = len(redis_conn.keys("driftfleet:cache:*"))

            small = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]
            second = spawn_worker(settings, "orphan-b", **FAST_REAPING)
            wait_registered(settings, redis_conn, "orphan-b")
            ready = time.monotonic()
            assert wait_status(client, small, timeout=60)["status"] == "succeeded"
            took = time.monotonic() - ready
            print(f"\nsmall job behind 6 orphaned chunks: done {took:.2f} s after the worker "
                  "was up")
            assert took < SKIP_BOUND_S, took
            # Removed, not just skipped: no record, nothing left queued, nothing planned.
            assert redis_conn.llen(queue_key) == 0
            assert not any(redis_conn.exists(Job.key_for(c)) for c in chunk_ids)
            assert len(redis_conn.keys("driftfleet:cache:*")) == cached
            Job.fetch(small, connection=redis_conn, serializer=JSONSerializer)  # still there
    finally:
        stop_session(first)
        if second is not None:
            stop_session(second)
