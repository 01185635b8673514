"""Shared fixtures: small scenarios, a real Redis (db 15 by default), real worker processes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEST_REDIS_URL = os.environ.get("DRIFTFLEET_TEST_REDIS_URL", "redis://127.0.0.1:6379/15")


def small_scenario(**overrides: Any) -> dict[str, Any]:
    """Four targets, two capabilities, three vehicles (two speeds) in the paper's field."""
    from driftfleet.schemas import examples

    scenario = examples.small_scenario()
    scenario.update(overrides)
    return scenario


def matrix_scenario() -> dict[str, Any]:
    """Two targets and one vehicle with a caller-given cost matrix: no planning at all."""
    from driftfleet.schemas import examples

    return examples.matrix_scenario()


@pytest.fixture
def scenario() -> dict[str, Any]:
    return small_scenario()


@pytest.fixture
def redis_conn() -> Iterator[Any]:
    """A real Redis connection on an emptied test database."""
    from redis import Redis

    conn = Redis.from_url(TEST_REDIS_URL)
    try:
        conn.ping()
    except Exception as exc:  # noqa: BLE001
        pytest.fail(f"Redis not reachable at {TEST_REDIS_URL} ({exc}); run scripts/test.sh")
    conn.flushdb()
    yield conn
    conn.flushdb()
    conn.close()


@pytest.fixture
def rq_settings(redis_conn: Any) -> Any:
    """Settings for the RQ backend on a queue of this test's own."""
    from driftfleet.service.settings import Settings

    return Settings(
        redis_url=TEST_REDIS_URL,
        queue_name=f"test-{uuid.uuid4().hex[:8]}",
        retry_interval_s=0,
    )


def worker_env(settings: Any, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DRIFTFLEET_")}
    env.update(
        REDIS_URL=settings.redis_url,
        DRIFTFLEET_QUEUE_NAME=settings.queue_name,
        DRIFTFLEET_FANOUT_MIN_CELLS=str(settings.fanout_min_cells),
        DRIFTFLEET_FANOUT_CHUNK_TARGETS=str(settings.fanout_chunk_targets),
        PYTHONPATH=str(ROOT),
        **extra,
    )
    return env


def start_worker(settings: Any, name: str, *args: str, **env: str) -> subprocess.Popen[bytes]:
    """A real `driftfleet worker` process on the settings' queue."""
    return subprocess.Popen(
        [sys.executable, "-m", "driftfleet", "worker", "--name", name, "--log-level", "warning",
         *args],
        env=worker_env(settings, **env),
        cwd=ROOT,
    )


def stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


@pytest.fixture
def worker(rq_settings: Any) -> Iterator[subprocess.Popen[bytes]]:
    process = start_worker(rq_settings, f"w-{uuid.uuid4().hex[:6]}")
    yield process
    stop(process)


def wait_status(client: Any, job_id: str, timeout: float = 120.0, headers: Any = None) -> dict:
    """Poll GET /v1/jobs/{id} until the job ends."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = client.get(f"/v1/jobs/{job_id}", headers=headers).json()
        if body["status"] in ("succeeded", "failed", "canceled"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish within {timeout} s")
