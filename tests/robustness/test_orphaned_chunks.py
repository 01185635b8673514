"""Orphaned fan-out helpers with real workers: when a parent job's worker is SIGKILLed (no
retry left), the helper sharing its batches stops after the batch it is on, deletes the batch
list and plans nothing more for the dead parent; the next job runs at once."""

from __future__ import annotations

import time
from typing import Any

from driftfleet.service.app import create_app
from fastapi.testclient import TestClient
from rq.job import Job, JobStatus
from rq.serializers import JSONSerializer

from tests.helpers.processes import wait_status
from tests.helpers.scenarios import matrix_scenario, small_scenario
from tests.robustness.conftest import kill_session, spawn_worker, stop_session
from tests.robustness.test_worker_death import wait_registered, wait_started

FAST_REAPING = {"DRIFTFLEET_WORKER_MONITOR_INTERVAL_S": "1", "DRIFTFLEET_HEARTBEAT_GRACE_S": "1"}
"""A dead worker's job counts as abandoned ~2 s after its last heartbeat (default ~20 s)."""
STOP_BOUND_S = 15.0
"""From the kill to the helper's end: ~2 s until the parent is reaped, plus the batch under
way (one target's field on a million cells, about a second; several on a loaded machine).
Planning the dead parent's remaining batches would take tens of seconds."""


def slow_fanout_request() -> dict[str, Any]:
    """30 targets on 1,000,000 cells: one batch (a target) takes about a second."""
    scenario = small_scenario()
    scenario["grid"] = {"cell_size": 1, "planner": "stencil", "stencil": 8}
    for v in scenario["vehicles"]:
        v["speed"] = 1.0
    scenario["targets"] += [
        {"id": f"X{i}", "position": [60 + 30 * i, 950 - 30 * i], "demands": ["A"]}
        for i in range(26)
    ]
    return {"scenario": scenario, "algorithm": "greedy"}


def helper_of(parent: str, conn: Any, timeout: float = 60) -> Job:
    """The parent's helper job, once it has started on the other worker."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for key in conn.scan_iter(match=f"rq:job:{parent}-chunk-*"):
            job = Job.fetch(
                key.decode().split(":", 2)[2], connection=conn, serializer=JSONSerializer
            )
            if job.get_status() == JobStatus.STARTED:
                return job
        time.sleep(0.05)
    raise AssertionError("no helper started")


def test_a_dead_parents_helper_stops_and_leaves_no_batches(
    rq_settings: Any, redis_conn: Any
) -> None:
    settings = rq_settings.model_copy(
        update={"retry_max": 0, "fanout_min_cells": 1000, "fanout_chunk_targets": 2}
    )
    workers = {
        name: spawn_worker(settings, name, **FAST_REAPING) for name in ("orphan-a", "orphan-b")
    }
    try:
        for name in workers:
            wait_registered(settings, redis_conn, name)
        with TestClient(create_app(settings)) as client:
            parent = client.post("/v1/jobs", json=slow_fanout_request()).json()["id"]
            owner = wait_started(parent, redis_conn).worker_name
            helper = helper_of(parent, redis_conn)
            assert helper.worker_name != owner
            killed = time.monotonic()
            kill_session(workers.pop(owner))  # mid-way through the parent's batches
            status = wait_status(client, parent, timeout=60)
            assert status["status"] == "failed" and status["error"]["code"] == "worker_died"

            deadline = killed + 60
            while helper.get_status(refresh=True) == JobStatus.STARTED:
                assert time.monotonic() < deadline, "the helper ran on for its dead parent"
                time.sleep(0.1)
            took = time.monotonic() - killed
            print(f"\nhelper of a dead parent stopped {took:.2f} s after the kill")
            assert took < STOP_BOUND_S, took
            result = helper.return_value()
            assert result is not None and "stopped" in result, result
            assert not list(redis_conn.scan_iter(match="driftfleet:fanout:*"))

            small = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]
            assert wait_status(client, small, timeout=30)["status"] == "succeeded"
    finally:
        for process in workers.values():
            stop_session(process)


def test_a_queued_helper_of_an_ended_parent_plans_nothing_and_takes_its_siblings(
    rq_settings: Any, redis_conn: Any
) -> None:
    """Helpers still queued when their parent ended: the first one a worker takes plans
    nothing, deletes the batch list, removes its queued siblings, and leaves no record."""
    from driftfleet.workers.runtime.fanout import helper_id
    from driftfleet.workers.runtime.rq_worker import PromptSimpleWorker
    from rq import Queue

    parent, todo = "gone-parent", "driftfleet:fanout:gone-parent:abcd1234"
    redis_conn.rpush(todo, 0, 1, 2)
    queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
    payload = {"planning": {}, "speed": 1.0, "task": {}, "batches": [[], [], []], "todo": todo}
    ids = [helper_id(parent, todo, h) for h in range(3)]
    for job_id in ids:
        queue.enqueue_call(
            "driftfleet.workers.runtime.jobs.plan_batches",
            args=(payload,),
            job_id=job_id,
            meta={"kind": "chunk", "parent": parent, "helpers": 3},
        )
    PromptSimpleWorker([queue], connection=redis_conn, serializer=JSONSerializer).work(burst=True)
    assert not redis_conn.exists(todo)
    assert queue.count == 0
    assert not any(redis_conn.exists(Job.key_for(job_id)) for job_id in ids)
