"""A Redis that stalls is not a Redis that is down. The queue Redis (AOF on, ``appendfsync
always``) is frozen with SIGSTOP for 2 s while the API is busy: no answer is a 503, the
requests made meanwhile are only delayed. A Redis frozen for longer than the API's read
timeout does get 503 with Retry-After, after that timeout."""

from __future__ import annotations

import signal
import threading
import time
import uuid
from typing import Any

from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from tests.conftest import matrix_scenario
from tests.robustness.conftest import RedisServer

STALL_S = 2.0


def freeze(server: RedisServer, seconds: float) -> threading.Thread:
    """SIGSTOP the redis-server now and SIGCONT it ``seconds`` later (in the background)."""
    assert server.process is not None
    server.process.send_signal(signal.SIGSTOP)

    def thaw() -> None:
        time.sleep(seconds)
        assert server.process is not None
        server.process.send_signal(signal.SIGCONT)

    thread = threading.Thread(target=thaw)
    thread.start()
    return thread


def test_stalled_redis_gives_no_503(redis_server: RedisServer) -> None:
    settings = Settings(redis_url=redis_server.url, queue_name=f"stall-{uuid.uuid4().hex[:8]}")
    answers: list[tuple[str, int, float]] = []
    with TestClient(create_app(settings)) as client:
        job_id = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]

        def load(kind: str, call: Any) -> None:
            stop = time.monotonic() + STALL_S + 1.5
            while time.monotonic() < stop:
                started = time.monotonic()
                status = call().status_code
                answers.append((kind, status, time.monotonic() - started))
                time.sleep(0.05)

        calls = {
            "submit": lambda: client.post("/v1/jobs", json={"scenario": matrix_scenario()}),
            "status": lambda: client.get(f"/v1/jobs/{job_id}"),
            "health": lambda: client.get("/v1/health"),
        }
        threads = [threading.Thread(target=load, args=item) for item in calls.items()]
        for t in threads:
            t.start()
        time.sleep(0.3)
        thaw = freeze(redis_server, STALL_S)
        for t in [*threads, thaw]:
            t.join()
    by_status: dict[int, int] = {}
    for _, status, _ in answers:
        by_status[status] = by_status.get(status, 0) + 1
    slowest = max(took for _, _, took in answers)
    print(
        f"\n{len(answers)} answers around a {STALL_S:.0f} s SIGSTOP: {by_status}; slowest "
        f"{slowest:.2f} s"
    )
    assert set(by_status) <= {200, 202}, by_status
    assert slowest > STALL_S - 0.5  # the stall did happen, and was waited out


def test_frozen_redis_is_503_after_the_read_timeout(redis_server: RedisServer) -> None:
    settings = Settings(
        redis_url=redis_server.url,
        queue_name=f"frozen-{uuid.uuid4().hex[:8]}",
        redis_read_timeout_s=1.0,
    )
    with TestClient(create_app(settings)) as client:
        assert client.get("/v1/health").status_code == 200
        thaw = freeze(redis_server, 3.0)
        try:
            started = time.monotonic()
            r = client.get("/v1/health")
            took = time.monotonic() - started
        finally:
            thaw.join()
        assert r.status_code == 503 and int(r.headers["Retry-After"]) > 0
        assert 0.9 < took < 2.0, took
        assert client.get("/v1/health").status_code == 200
