"""Service benchmark: job latency, throughput with 1 and 2 workers, cold/cached/moved matrices.

Runs real processes on loopback: Redis (the one on 127.0.0.1:6379 by default, a db of its own),
`driftfleet worker` processes and the API in-process through FastAPI's TestClient.

    python -m benchmarks.bench_service [--quick]

Figures are ratios against a baseline measured in the same run: throughput against one worker,
cached and moved-vehicle cost-matrix times against the cold one.
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "service.md"
REDIS_URL = os.environ.get("DRIFTFLEET_BENCH_REDIS_URL", "redis://127.0.0.1:6379/14")


def small_request() -> dict[str, Any]:
    from driftfleet.schemas.examples import small_scenario

    return {"scenario": small_scenario(), "algorithm": "dtaa", "seed": 0}


def paper_request(cell_size: float, planner: str = "stencil") -> dict[str, Any]:
    from driftfleet.paper.scenarios import paper_scenario

    scenario = paper_scenario(50, 3, 0, cell_size=cell_size, stencil=16)
    scenario["grid"]["planner"] = planner
    return {"scenario": scenario, "algorithm": "dtaa"}


def start_workers(settings: Any, count: int) -> list[subprocess.Popen[bytes]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DRIFTFLEET_")}
    env.update(
        REDIS_URL=settings.redis_url,
        DRIFTFLEET_QUEUE_NAME=settings.queue_name,
        PYTHONPATH=str(ROOT),
    )
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "driftfleet",
                "worker",
                "--log-level",
                "warning",
                "--name",
                f"bench-{uuid.uuid4().hex[:6]}",
            ],
            env=env,
            cwd=ROOT,
        )
        for _ in range(count)
    ]
    time.sleep(1.5)  # let them import and register
    return procs


def stop_workers(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()


def wait(client: Any, job_id: str, timeout: float = 600) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = client.get(f"/v1/jobs/{job_id}").json()
        if body["status"] in ("succeeded", "failed"):
            if body["status"] == "failed":
                raise RuntimeError(body)
            return body
        time.sleep(0.01)
    raise TimeoutError(job_id)


def latency(client: Any, request: dict[str, Any], repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        job_id = client.post("/v1/jobs", json=request).json()["id"]
        wait(client, job_id)
        client.get(f"/v1/jobs/{job_id}/result")
        out.append(time.perf_counter() - t)
    return out


def throughput(client: Any, request: dict[str, Any], jobs: int) -> float:
    t = time.perf_counter()
    ids = [client.post("/v1/jobs", json={**request, "seed": i}).json()["id"] for i in range(jobs)]
    for job_id in ids:
        wait(client, job_id)
    return jobs / (time.perf_counter() - t)


def matrix_times(client: Any, request: dict[str, Any]) -> dict[str, float]:
    def run(req: dict[str, Any]) -> dict[str, Any]:
        job_id = client.post("/v1/jobs", json=req).json()["id"]
        wait(client, job_id)
        return client.get(f"/v1/jobs/{job_id}/result?format=summary").json()["runtime_s"]

    cold = run(request)
    cached = run(request)
    moved = copy.deepcopy(request)
    for v in moved["scenario"]["vehicles"]:
        v["position"] = [min(990.0, v["position"][0] + 7.0), v["position"][1]]
    moved_rt = run(moved)
    # The stencil reuses every target's field; any-angle plans one forward search per vehicle.
    forward = request["scenario"]["grid"]["planner"] == "anyangle"
    m = len(request["scenario"]["vehicles"])
    assert cached["cache_hit"] and moved_rt["fields_computed"] == (m if forward else 0)
    return {
        "cold": cold["cost_matrix"],
        "cached": cached["cost_matrix"],
        "moved": moved_rt["cost_matrix"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats (CI smoke)")
    args = parser.parse_args(argv)
    from driftfleet.service.app import create_app
    from driftfleet.service.settings import Settings
    from fastapi.testclient import TestClient
    from redis import Redis

    repeats, jobs = (5, 10) if args.quick else (20, 40)
    Redis.from_url(REDIS_URL).flushdb()
    base = Settings(redis_url=REDIS_URL, queue_name=f"bench-{uuid.uuid4().hex[:6]}")
    rows: list[tuple[str, str, str]] = []
    small = small_request()
    rates = {}
    for count in (1, 2):
        settings = base.model_copy(update={"queue_name": f"{base.queue_name}-{count}"})
        procs = start_workers(settings, count)
        try:
            with TestClient(create_app(settings)) as client:
                if count == 1:
                    lat = latency(client, small, repeats)
                    rows.append(
                        (
                            "job latency, small scenario (submit to result), median",
                            f"{statistics.median(lat) * 1000:.0f} ms",
                            f"p90 {sorted(lat)[int(0.9 * (len(lat) - 1))] * 1000:.0f} ms",
                        )
                    )
                rates[count] = throughput(client, small, jobs)
                if count == 1:
                    for cell in (10.0,) if args.quick else (10.0, 5.0):
                        for planner in ("stencil", "anyangle"):
                            t = matrix_times(client, paper_request(cell, planner))
                            label = "16 dirs" if planner == "stencil" else "any-angle"
                            moved = (
                                "targets' fields reused"
                                if planner == "stencil"
                                else "a forward search each, targets' fields reused"
                            )
                            rows.append(
                                (
                                    f"cost matrix n50 m10, {cell:g} m cells, {label}: cold",
                                    f"{t['cold']:.3f} s",
                                    "1.00x",
                                )
                            )
                            rows.append(
                                (
                                    "  identical request (cached fields)",
                                    f"{t['cached']:.3f} s",
                                    f"{t['cached'] / t['cold']:.2f}x of cold",
                                )
                            )
                            rows.append(
                                (
                                    f"  every vehicle moved ({moved})",
                                    f"{t['moved']:.3f} s",
                                    f"{t['moved'] / t['cold']:.2f}x of cold",
                                )
                            )
        finally:
            stop_workers(procs)
    rows.insert(1, (f"throughput, 1 worker ({jobs} small jobs)", f"{rates[1]:.1f} jobs/s", "1.00x"))
    rows.insert(
        2,
        (
            f"throughput, 2 workers ({jobs} small jobs)",
            f"{rates[2]:.1f} jobs/s",
            f"{rates[2] / rates[1]:.2f}x of 1 worker",
        ),
    )
    lines = ["| measure | value | ratio |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    table = "\n".join(lines)
    print(table)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(
        f"<!-- python -m benchmarks.bench_service{' --quick' if args.quick else ''}, "
        f"{time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores -->\n{table}\n"
    )
    Redis.from_url(REDIS_URL).flushdb()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
