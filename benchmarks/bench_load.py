"""Load benchmark: many concurrent clients against the real service on loopback.

Starts ``driftfleet serve`` (uvicorn, RQ backend) and N ``driftfleet worker`` processes on a
queue of their own, then runs C concurrent HTTP clients for S seconds; each submits a small
scenario, polls it to completion and submits the next. After S seconds no new job is
submitted and every accepted one is waited for. Reports accepted, succeeded, failed, 5xx, p50 /
p99 submit latency and jobs/s, prints a markdown table and writes it to ``--out``.

    python -m benchmarks.bench_load [--clients 50] [--seconds 60] [--workers 2]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import platform
import socket
import statistics
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
from driftfleet.schemas.examples import matrix_scenario, small_scenario

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_REDIS_URL = os.environ.get("DRIFTFLEET_TEST_REDIS_URL", "redis://127.0.0.1:6379/15")
POLL_S = 0.1
DRAIN_S = 120.0
"""How long accepted jobs may take to finish once submitting stopped."""


@dataclass
class Tally:
    submit_latency_s: list[float] = field(default_factory=list)
    accepted: list[str] = field(default_factory=list)
    refused: dict[int, int] = field(default_factory=dict)
    server_errors: int = 0
    transport_errors: int = 0
    succeeded: int = 0
    failed: list[dict[str, Any]] = field(default_factory=list)
    unfinished: int = 0
    first_submit: float = 0.0
    last_done: float = 0.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env(redis_url: str, queue: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DRIFTFLEET_")}
    env.update(REDIS_URL=redis_url, DRIFTFLEET_QUEUE_NAME=queue, PYTHONPATH=str(ROOT))
    return env


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(15)


async def _client(
    http: httpx.AsyncClient, request: dict[str, Any], until: float, tally: Tally
) -> None:
    while time.monotonic() < until:
        started = time.monotonic()
        try:
            r = await http.post("/v1/jobs", json=request)
        except httpx.HTTPError:
            tally.transport_errors += 1
            await asyncio.sleep(POLL_S)
            continue
        tally.submit_latency_s.append(time.monotonic() - started)
        if r.status_code >= 500:
            tally.server_errors += 1
            continue
        if r.status_code != 202:
            tally.refused[r.status_code] = tally.refused.get(r.status_code, 0) + 1
            continue
        job_id = r.json()["id"]
        tally.accepted.append(job_id)
        await _wait(http, job_id, time.monotonic() + DRAIN_S + (until - time.monotonic()), tally)


async def _wait(http: httpx.AsyncClient, job_id: str, deadline: float, tally: Tally) -> None:
    while time.monotonic() < deadline:
        await asyncio.sleep(POLL_S)
        try:
            r = await http.get(f"/v1/jobs/{job_id}")
        except httpx.HTTPError:
            tally.transport_errors += 1
            continue
        if r.status_code >= 500:
            tally.server_errors += 1
            continue
        body = r.json()
        if body["status"] == "succeeded":
            tally.succeeded += 1
            tally.last_done = time.monotonic()
            return
        if body["status"] == "failed":
            tally.failed.append({"id": job_id, **(body.get("error") or {})})
            tally.last_done = time.monotonic()
            return
    tally.unfinished += 1


async def _drive(base_url: str, clients: int, seconds: float, request: dict[str, Any]) -> Tally:
    tally = Tally()
    limits = httpx.Limits(max_connections=clients + 10, max_keepalive_connections=clients + 10)
    async with httpx.AsyncClient(base_url=base_url, timeout=30.0, limits=limits) as http:
        tally.first_submit = time.monotonic()
        until = tally.first_submit + seconds
        await asyncio.gather(*(_client(http, request, until, tally) for _ in range(clients)))
    return tally


def _wait_healthy(base_url: str, server: subprocess.Popen[bytes], timeout: float = 30) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError("the API server exited at start-up")
        try:
            if httpx.get(f"{base_url}/v1/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError("the API server did not become healthy")


def _percentile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    if len(values) == 1:
        return values[0]
    return statistics.quantiles(values, n=100, method="inclusive")[int(q) - 1]


def run(
    clients: int = 50,
    seconds: float = 60.0,
    workers: int = 2,
    scenario: str = "matrix",
    redis_url: str = DEFAULT_REDIS_URL,
) -> dict[str, Any]:
    """Run the benchmark and return its numbers (processes are always cleaned up)."""
    queue = f"bench-{uuid.uuid4().hex[:8]}"
    env = _env(redis_url, queue)
    port = free_port()
    base_url = f"http://127.0.0.1:{port}"
    request = {
        "scenario": matrix_scenario() if scenario == "matrix" else small_scenario(),
        "algorithm": "greedy",
    }
    procs: list[subprocess.Popen[bytes]] = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "driftfleet",
                    "serve",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(port),
                    "--log-level",
                    "warning",
                ],
                env=env,
                cwd=ROOT,
            )
        )
        for i in range(workers):
            procs.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "driftfleet",
                        "worker",
                        "--name",
                        f"{queue}-w{i}",
                        "--log-level",
                        "warning",
                    ],
                    env=env,
                    cwd=ROOT,
                )
            )
        _wait_healthy(base_url, procs[0])
        tally = asyncio.run(_drive(base_url, clients, seconds, request))
    finally:
        for process in procs:
            _stop(process)
        _forget(redis_url, queue, locals().get("tally"))
    elapsed = max(1e-9, (tally.last_done or time.monotonic()) - tally.first_submit)
    lat = sorted(tally.submit_latency_s)
    return {
        "clients": clients,
        "seconds": seconds,
        "workers": workers,
        "scenario": scenario,
        "accepted": len(tally.accepted),
        "succeeded": tally.succeeded,
        "failed": len(tally.failed),
        "unfinished": tally.unfinished,
        "server_errors": tally.server_errors,
        "transport_errors": tally.transport_errors,
        "refused": tally.refused,
        "submit_p50_ms": 1000 * _percentile(lat, 50),
        "submit_p99_ms": 1000 * _percentile(lat, 99),
        "jobs_per_s": tally.succeeded / elapsed,
        "failures": tally.failed[:5],
    }


def _forget(redis_url: str, queue: str, tally: Tally | None) -> None:
    """Delete the benchmark's jobs and queue keys from the (shared) Redis."""
    try:
        from redis import Redis

        conn = Redis.from_url(redis_url, socket_connect_timeout=1, socket_timeout=5)
        keys = list(conn.scan_iter(match=f"*{queue}*", count=1000))
        if tally is not None:
            keys += [f"rq:job:{job_id}" for job_id in tally.accepted]
            keys += [f"rq:results:{job_id}" for job_id in tally.accepted]
        for start in range(0, len(keys), 500):
            conn.delete(*keys[start : start + 500])
        conn.close()
    except Exception as exc:
        print(f"warning: could not clean Redis: {exc}", file=sys.stderr)


def table(numbers: dict[str, Any]) -> str:
    n = numbers
    return "\n".join(
        [
            f"Load: {n['clients']} concurrent clients for {n['seconds']:g} s, "
            f"{n['workers']} workers, `{n['scenario']}` scenario, "
            f"loopback ({platform.node()}, {os.cpu_count()} CPUs)",
            "",
            "| accepted | succeeded | failed | unfinished | 5xx "
            "| submit p50 | submit p99 | jobs/s |",
            "|---:|---:|---:|---:|---:|---:|---:|---:|",
            f"| {n['accepted']} | {n['succeeded']} | {n['failed']} | {n['unfinished']} | "
            f"{n['server_errors']} | {n['submit_p50_ms']:.1f} ms | {n['submit_p99_ms']:.1f} ms | "
            f"{n['jobs_per_s']:.1f} |",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--scenario", choices=("matrix", "small"), default="matrix")
    parser.add_argument("--redis-url", default=DEFAULT_REDIS_URL)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "load.md"))
    args = parser.parse_args(argv)
    numbers = run(args.clients, args.seconds, args.workers, args.scenario, args.redis_url)
    text = table(numbers)
    print(text)
    if numbers["failures"]:
        print("failures:", numbers["failures"], file=sys.stderr)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    ok = numbers["accepted"] == numbers["succeeded"] and numbers["server_errors"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
