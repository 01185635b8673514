"""Redis outage with real processes: a private redis-server (AOF on, so nothing is lost) is
SIGKILLed while a job runs; the API answers 503 with Retry-After within a second and health
says so; the server comes back on the same port and everything works again, without
restarting the app or the worker, and every job accepted before the outage still succeeds."""

from __future__ import annotations

import time
import uuid
from typing import Any

from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from tests.helpers.processes import start_worker, stop, wait_status
from tests.helpers.scenarios import matrix_scenario, small_scenario
from tests.robustness.conftest import RedisServer

OUTAGE_RESPONSE_S = 1.0
RECOVERY_S = 30.0


def timed(call: Any) -> tuple[Any, float]:
    started = time.monotonic()
    response = call()
    return response, time.monotonic() - started


def assert_unavailable(response: Any, took: float) -> None:
    assert response.status_code == 503, response.text
    assert int(response.headers["Retry-After"]) > 0
    assert took < OUTAGE_RESPONSE_S, took


def test_outage_answers_503_and_recovers(redis_server: RedisServer) -> None:
    settings = Settings(
        redis_url=redis_server.url, queue_name=f"outage-{uuid.uuid4().hex[:8]}", retry_interval_s=0
    )
    worker = start_worker(settings, "outage-worker")
    try:
        with TestClient(create_app(settings)) as client:
            before = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]
            assert wait_status(client, before, timeout=60)["status"] == "succeeded"
            slow = {"scenario": small_scenario(), "algorithm": "hgs", "options": {"time_limit": 3}}
            running = client.post("/v1/jobs", json=slow).json()["id"]
            deadline = time.monotonic() + 30
            while client.get(f"/v1/jobs/{running}").json()["status"] != "running":
                assert time.monotonic() < deadline
                time.sleep(0.05)

            redis_server.kill()
            timings = {}
            r, timings["submit"] = timed(
                lambda: client.post("/v1/jobs", json={"scenario": matrix_scenario()})
            )
            assert_unavailable(r, timings["submit"])
            r, timings["status"] = timed(lambda: client.get(f"/v1/jobs/{before}"))
            assert_unavailable(r, timings["status"])
            r, timings["result"] = timed(lambda: client.get(f"/v1/jobs/{before}/result"))
            assert_unavailable(r, timings["result"])
            r, timings["health"] = timed(lambda: client.get("/v1/health"))
            assert_unavailable(r, timings["health"])
            assert r.json()["status"] == "degraded" and r.json()["redis"] == "unreachable"
            time.sleep(2.0)  # the outage lasts a little
            assert worker.poll() is None, "the worker must outlive the outage"

            redis_server.start()  # same port, same AOF directory
            back = time.monotonic()
            health = client.get("/v1/health")
            first_health = health.status_code
            while health.status_code != 200:
                assert time.monotonic() - back < 5
                time.sleep(0.1)
                health = client.get("/v1/health")
            assert health.json()["status"] == "ok" and health.json()["redis"] == "ok"

            # Nothing was lost: the earlier result is still there, the job that was running
            # when Redis died is retried (its heartbeat expires) and succeeds.
            assert client.get(f"/v1/jobs/{before}/result").status_code == 200
            assert wait_status(client, running, timeout=RECOVERY_S)["status"] == "succeeded"
            after = client.post("/v1/jobs", json={"scenario": matrix_scenario()})
            assert after.status_code == 202
            assert wait_status(client, after.json()["id"], timeout=RECOVERY_S)["status"] == (
                "succeeded"
            )
            assert client.get(f"/v1/jobs/{after.json()['id']}/result").status_code == 200
            assert worker.poll() is None
            print(
                f"\noutage response times (s): {timings}; first health after restart: "
                f"{first_health}; recovered in {time.monotonic() - back:.1f} s"
            )
    finally:
        stop(worker)
