"""Fixtures: small scenarios, a real Redis (db 15 by default), real worker processes.

The helpers behind them live in tests/helpers/; tests import them from there."""

from __future__ import annotations

import subprocess
import uuid
from collections.abc import Iterator
from typing import Any

import pytest

from tests.helpers.processes import (
    ROOT,
    TEST_REDIS_URL,
    start_worker,
    stop,
    wait_status,
    worker_env,
)
from tests.helpers.scenarios import matrix_scenario, small_scenario

__all__ = [
    "ROOT",
    "TEST_REDIS_URL",
    "matrix_scenario",
    "small_scenario",
    "start_worker",
    "stop",
    "wait_status",
    "worker_env",
]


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
    except Exception as exc:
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


@pytest.fixture
def worker(rq_settings: Any) -> Iterator[subprocess.Popen[bytes]]:
    process = start_worker(rq_settings, f"w-{uuid.uuid4().hex[:6]}")
    yield process
    stop(process)


SLOW_FOLDERS = ("tests/integration/", "tests/robustness/", "tests/benchmarks/")
"""Real worker processes, private redis-servers, fault injection, the paper study: the fast
lane (``bash scripts/test.sh -m "not slow"``) leaves these out; CI runs everything."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.nodeid.startswith(SLOW_FOLDERS):
            item.add_marker(pytest.mark.slow)
