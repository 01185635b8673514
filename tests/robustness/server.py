"""A real `driftfleet serve` (uvicorn) on loopback, for what only a real server shows:
connection deadlines, concurrent requests on its event loop, its memory."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx

from tests.conftest import ROOT, stop, worker_env
from tests.robustness.conftest import free_port


def rss_mib(pid: int) -> float:
    """Resident memory of a process (from /proc), MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@contextlib.contextmanager
def serve(settings: Any, **env: str) -> Iterator[tuple[str, subprocess.Popen[bytes]]]:
    """``driftfleet serve`` with the settings' Redis and queue (no worker: jobs just wait),
    plus DRIFTFLEET_* overrides; yields (base URL, process)."""
    port = free_port()
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "driftfleet",
            "serve",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        env=worker_env(settings, **env),
        cwd=ROOT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while True:  # the app imports numpy, pydantic, FastAPI: a few seconds on a busy box
            try:
                if httpx.get(f"{url}/v1/health", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert process.poll() is None and time.monotonic() < deadline, "serve did not start"
            time.sleep(0.1)
        yield url, process
    finally:
        stop(process)
