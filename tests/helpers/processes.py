"""Real processes for the tests: `driftfleet worker` and `driftfleet serve`, free ports, polling."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
TEST_REDIS_URL = os.environ.get("DRIFTFLEET_TEST_REDIS_URL", "redis://127.0.0.1:6379/15")


def free_port() -> int:
    """A TCP port on loopback that nothing listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def worker_env(settings: Any, **extra: str) -> dict[str, str]:
    """The environment of a worker on ``settings``' Redis and queue (no stray DRIFTFLEET_*)."""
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


def start_worker(
    settings: Any, name: str, *args: str, new_session: bool = False, **env: str
) -> subprocess.Popen[bytes]:
    """A real `driftfleet worker` process on the settings' queue; with ``new_session`` it
    leads a session of its own, so its work-horse and scheduler can be killed with it."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "driftfleet",
            "worker",
            "--name",
            name,
            "--log-level",
            "warning",
            *args,
        ],
        env=worker_env(settings, **env),
        cwd=ROOT,
        start_new_session=new_session,
    )


def stop(process: subprocess.Popen[bytes]) -> None:
    """Terminate a process, killing it if it does not exit within 10 s."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10)


def wait_healthy(url: str, timeout: float = 60.0) -> None:
    """Poll ``url``/v1/health until it answers 200."""
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/v1/health", timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"{url} did not become healthy within {timeout} s")


@contextmanager
def start_api(port: int, *args: str, **env: str) -> Iterator[subprocess.Popen[bytes]]:
    """`driftfleet serve` on loopback ``port`` (embedded executor unless REDIS_URL is given),
    healthy on entry and stopped on exit."""
    environment = {
        k: v for k, v in os.environ.items() if k != "REDIS_URL" and not k.startswith("DRIFTFLEET_")
    }
    environment.update(env)
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "driftfleet",
            "serve",
            "--port",
            str(port),
            "--log-level",
            "warning",
            *args,
        ],
        cwd=ROOT,
        env=environment,
    )
    try:
        wait_healthy(f"http://127.0.0.1:{port}")
        yield server
    finally:
        stop(server)


def wait_status(client: Any, job_id: str, timeout: float = 120.0, headers: Any = None) -> dict:
    """Poll GET /v1/jobs/{id} until the job ends."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = client.get(f"/v1/jobs/{job_id}", headers=headers).json()
        if body["status"] in ("succeeded", "failed", "canceled"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish within {timeout} s")
