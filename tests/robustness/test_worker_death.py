"""Worker death with real processes: the job is retried on another worker, or ends failed with
a reason, within WORKER_DEATH_BOUND_S; it is never left running.

The bound (docs/operating.md, "Faults"): a worker heartbeats its job every worker_monitor_interval_s
(10 s); the job counts as abandoned heartbeat_grace_s (10 s) after the last heartbeat; a live
worker (idle or busy) cleans the registry every maintenance_interval_s (5 s), and the API does
it when it is asked about a running job whose heartbeat expired. So 10 + 10 + 5 = 25 s, plus
slack for process scheduling.
"""

from __future__ import annotations

import os
import signal
import time
from typing import Any

from driftfleet.service.app import create_app
from fastapi.testclient import TestClient
from rq.job import Job, JobStatus
from rq.serializers import JSONSerializer
from rq.worker import Worker

from tests.helpers.processes import wait_status
from tests.helpers.scenarios import small_scenario
from tests.robustness.conftest import children, kill_session, spawn_worker, stop_session

WORKER_DEATH_BOUND_S = 30.0
"""What docs/operating.md "Faults" promises: from SIGKILL to the job requeued (or failed)."""
SLOW = {"scenario": small_scenario(), "algorithm": "hgs", "options": {"time_limit": 12}}
"""Long enough that a second worker (numpy, SciPy and PyVRP imports) registers while it runs,
even on a loaded 2-core machine."""


def fetch(job_id: str, conn: Any) -> Job:
    return Job.fetch(job_id, connection=conn, serializer=JSONSerializer)


def wait_started(job_id: str, conn: Any, timeout: float = 30) -> Job:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = fetch(job_id, conn)
        if job.get_status() == JobStatus.STARTED and job.worker_name:
            return job
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not start within {timeout} s")


def wait_registered(settings: Any, conn: Any, name: str, timeout: float = 30) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if any(w.name == name for w in Worker.all(connection=conn)):
            return
        time.sleep(0.05)
    raise AssertionError(f"worker {name} did not register within {timeout} s")


def test_killed_worker_job_is_retried_on_the_other(rq_settings: Any, redis_conn: Any) -> None:
    first = spawn_worker(rq_settings, "death-a")
    second = None
    try:
        with TestClient(create_app(rq_settings)) as client:
            job_id = client.post("/v1/jobs", json=SLOW).json()["id"]
            assert wait_started(job_id, redis_conn).worker_name == "death-a"
            second = spawn_worker(rq_settings, "death-b")
            wait_registered(rq_settings, redis_conn, "death-b")
            time.sleep(1.0)  # well into the job
            assert fetch(job_id, redis_conn).get_status() == JobStatus.STARTED
            killed = kill_session(first)
            assert len(killed) >= 2  # the worker and its work-horse (and its scheduler)
            died = time.monotonic()
            # Watch Redis directly, not the API, which would reap the job itself: this
            # measures the surviving worker's own maintenance.
            while True:
                job = fetch(job_id, redis_conn)
                if job.get_status() != JobStatus.STARTED or job.worker_name != "death-a":
                    break
                assert time.monotonic() - died < WORKER_DEATH_BOUND_S, "job left running"
                time.sleep(0.1)
            requeued = time.monotonic() - died
            status = wait_status(client, job_id, timeout=60)
            assert status["status"] == "succeeded", status
            assert fetch(job_id, redis_conn).worker_name == "death-b"
            assert client.get(f"/v1/jobs/{job_id}/result").status_code == 200
            print(f"\nworker death -> job requeued after {requeued:.1f} s")
    finally:
        stop_session(first)
        if second is not None:
            stop_session(second)


def test_lone_worker_death_fails_the_job_with_a_reason(rq_settings: Any, redis_conn: Any) -> None:
    settings = rq_settings.model_copy(update={"retry_max": 0})
    only = spawn_worker(settings, "death-only")
    try:
        with TestClient(create_app(settings)) as client:
            job_id = client.post("/v1/jobs", json=SLOW).json()["id"]
            wait_started(job_id, redis_conn)
            time.sleep(1.0)
            kill_session(only)
            died = time.monotonic()
            # No worker is left: only the API notices, when it is polled.
            status = wait_status(client, job_id, timeout=WORKER_DEATH_BOUND_S)
            took = time.monotonic() - died
            assert status["status"] == "failed", status
            assert status["error"]["code"] == "worker_died", status
            assert "died" in status["error"]["message"]
            print(f"\nlone worker death -> job failed after {took:.1f} s")
    finally:
        stop_session(only)


def test_killed_work_horse_is_retried(rq_settings: Any, redis_conn: Any) -> None:
    worker = spawn_worker(rq_settings, "horse-killer")
    try:
        with TestClient(create_app(rq_settings)) as client:
            job_id = client.post("/v1/jobs", json=SLOW).json()["id"]
            wait_started(job_id, redis_conn)
            time.sleep(1.0)
            # The horse is the child rq put in a process group of its own.
            horses = [p for p in children(worker.pid) if os.getpgid(p) == p]
            assert len(horses) == 1, horses
            os.kill(horses[0], signal.SIGKILL)
            status = wait_status(client, job_id, timeout=60)
            assert status["status"] == "succeeded", status
            assert fetch(job_id, redis_conn).retries_left == rq_settings.retry_max - 1
            assert worker.poll() is None  # the worker itself lives on
    finally:
        stop_session(worker)
