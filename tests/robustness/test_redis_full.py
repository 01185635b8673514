"""A queue Redis that is full (maxmemory with noeviction) refuses writes: the API answers 503
with Retry-After, not 500, and recovers once there is room again."""

from __future__ import annotations

import uuid

from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient
from redis import Redis

from tests.helpers.scenarios import matrix_scenario
from tests.robustness.conftest import RedisServer


def test_full_redis_answers_503_then_recovers(redis_server: RedisServer) -> None:
    conn = Redis.from_url(redis_server.url)
    used = int(conn.info("memory")["used_memory"])
    conn.config_set("maxmemory", used + 200_000)
    filler = b"x" * 10_000
    i = 0
    try:
        while True:  # fill it up to the limit
            conn.set(f"filler:{i}", filler)
            i += 1
    except Exception:
        pass
    settings = Settings(redis_url=redis_server.url, queue_name=f"full-{uuid.uuid4().hex[:8]}")
    with TestClient(create_app(settings)) as client:
        r = client.post("/v1/jobs", json={"scenario": matrix_scenario()})
        assert r.status_code == 503, r.text
        assert int(r.headers["Retry-After"]) > 0
        assert "OutOfMemoryError" in r.json()["message"]
        conn.config_set("maxmemory", 0)  # the operator makes room
        assert client.post("/v1/jobs", json={"scenario": matrix_scenario()}).status_code == 202
