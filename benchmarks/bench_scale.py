"""Scale benchmark: time and peak RSS against cells and targets, the 1 M-cell memory bound,
cold / identical / moved-vehicle jobs and 1 vs 2 workers through the queue, and the
assignment algorithms at n500 m100.

    python -m benchmarks.bench_scale [--section cells|targets|memory|queue|assignment ...]
    python -m benchmarks.bench_scale --section fanout   # 1 vs 2 workers in turn: 1, 2, 1, ..., 1
    python -m benchmarks.bench_scale --section large   # the full-size job, ~15 min

Every solve runs in a child process under ``/usr/bin/time`` so that its peak RSS is measured
(for a worker: the largest of the worker and its work-horses). Ratios are against a baseline
of the same run. Each section takes a few minutes on a 2-core machine; the tables go to
``benchmarks/results/scale.md``.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks.bench_service import REDIS_URL
from benchmarks.scale_scenarios import scale_scenario

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "scale.md"
TIME = ["/usr/bin/time", "-f", "%e %M"]
JOB_TIMEOUT_S = 3600
"""The 500-target job at a million cells runs longer than the default 600 s."""


def timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Run ``cmd`` under /usr/bin/time: (wall s, peak RSS MiB, stdout)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as log:
        r = subprocess.run(
            [*TIME[:1], "-o", log.name, *TIME[1:], *cmd],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=env,
            check=False,
        )
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-2000:])
        wall, kib = log.read().split()[-2:]
    return float(wall), int(kib) / 1024, r.stdout


def cli_solve(request: dict[str, Any], algorithm: str = "dtaa") -> dict[str, Any]:
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(request, f)
    try:
        wall, rss, out = timed(
            [sys.executable, "-m", "driftfleet", "solve", f.name, "--json", "-q", "-a", algorithm]
        )
    finally:
        os.unlink(f.name)
    summary = json.loads(out)
    return {"wall": wall, "rss": rss, "rt": summary["runtime_s"]}


def row(label: str, cells: int, n: int, m: int, speeds: int, res: dict[str, Any]) -> str:
    rt = res["rt"]
    return (
        f"| {label} | {cells:,} | {n} | {m} | {speeds} | {res['wall']:.1f} | "
        f"{res['rss']:.0f} | {rt['fields_computed']} | {rt.get('fields_replanned', 0)} |"
    )


HEADER = (
    "| run | cells | targets | vehicles | speeds | wall (s) | peak RSS (MiB) | "
    "fields planned | fields planned again for legs |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
)


def slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    """Least-squares exponent of ys against xs (log-log)."""
    lx, ly = [math.log(x) for x in xs], [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly, strict=True)) / sum(
        (a - mx) ** 2 for a in lx
    )


def section_cells() -> str:
    lines, xs, ys = [HEADER], [], []
    for side in (100, 200, 500, 1000):
        res = cli_solve({"scenario": scale_scenario(side, 50)})
        lines.append(row("CLI, cold", side * side, 50, 10, 1, res))
        xs.append(side * side)
        ys.append(res["rt"]["cost_matrix"] + 1e-9)
    return "\n".join(lines) + (
        f"\n\nCost-matrix time grows as cells^{slope(xs, ys):.2f} (least squares over the rows)."
    )


def section_targets() -> str:
    lines, xs, ys = [HEADER], [], []
    for n in (50, 100, 200, 500):
        m = 100 if n == 500 else 10
        res = cli_solve({"scenario": scale_scenario(300, n, m)})
        lines.append(row("CLI, cold", 90_000, n, m, 1, res))
        xs.append(n)
        ys.append(res["rt"]["cost_matrix"])
    return "\n".join(lines) + (
        f"\n\nCost-matrix time grows as targets^{slope(xs, ys):.2f} (least squares over the rows)."
    )


def section_memory() -> str:
    res = cli_solve({"scenario": scale_scenario(1000, 120, 10, 2)})
    return "\n".join([HEADER, row("CLI, cold (the 2 GiB bound)", 1_000_000, 120, 10, 2, res)])


def start_workers(settings: Any, count: int, tag: str) -> list[subprocess.Popen[str]]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("DRIFTFLEET_")}
    env.update(
        REDIS_URL=settings.redis_url,
        DRIFTFLEET_QUEUE_NAME=settings.queue_name,
        DRIFTFLEET_JOB_TIMEOUT_S=str(settings.job_timeout_s),
        PYTHONPATH=str(ROOT),
    )
    procs = []
    for i in range(count):
        log = Path(tempfile.gettempdir()) / f"bench-scale-{tag}-{i}.time"
        procs.append(
            subprocess.Popen(
                [
                    *TIME[:1],
                    "-o",
                    str(log),
                    "-f",
                    "%e %M %U %S",
                    sys.executable,
                    "-m",
                    "driftfleet",
                    "worker",
                    "--log-level",
                    "warning",
                    "--name",
                    f"scale-{uuid.uuid4().hex[:6]}",
                ],
                env=env,
                cwd=ROOT,
                text=True,
            )
        )
    return procs


def stop_workers(procs: list[subprocess.Popen[str]], tag: str) -> tuple[float, float]:
    """Stop the workers: the largest peak RSS (MiB) among them and their work-horses, and the
    CPU seconds (user + system) they all used."""
    for p in procs:
        # SIGTERM to the worker under /usr/bin/time, which then reports and exits.
        children = Path(f"/proc/{p.pid}/task/{p.pid}/children").read_text().split()
        for child in children:
            os.kill(int(child), signal.SIGTERM)
    for p in procs:
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            p.kill()
    peaks, cpu = [], 0.0
    for i in range(len(procs)):
        log = Path(tempfile.gettempdir()) / f"bench-scale-{tag}-{i}.time"
        kib, user, system = log.read_text().split()[-3:]
        peaks.append(int(kib) / 1024)
        cpu += float(user) + float(system)
        log.unlink()
    return max(peaks), cpu


def warm_up(client: Any, settings: Any, redis: Any, count: int) -> None:
    """Wait until the workers listen and run one small job on each. The job gives its own
    cost matrix, so it plans nothing and leaves nothing in the cache."""
    from driftfleet.schemas.examples import matrix_scenario
    from rq import Queue, Worker
    from rq.serializers import JSONSerializer

    queue = Queue(settings.queue_name, connection=redis, serializer=JSONSerializer)
    deadline = time.monotonic() + 120
    while Worker.count(queue=queue) < count:
        assert time.monotonic() < deadline, "workers did not register"
        time.sleep(0.1)
    for _ in range(count):
        queue_run(client, {"scenario": matrix_scenario(), "algorithm": "greedy"})


def poll_until_done(client: Any, job_id: str) -> None:
    """Poll every 10 ms at first, backing off to 0.5 s: this process (API and poller) runs on
    the cores the workers are measured on, so it polls rarely; the time is taken from the
    job's own end (see `queue_run`), not from when a poll happened to see it."""
    deadline, poll = time.monotonic() + JOB_TIMEOUT_S, 0.01
    while time.monotonic() < deadline:
        body = client.get(f"/v1/jobs/{job_id}").json()
        if body["status"] == "failed":
            raise RuntimeError(body)
        if body["status"] == "succeeded":
            return
        time.sleep(poll)
        poll = min(0.5, poll * 1.5)
    raise TimeoutError(job_id)


def queue_run(client: Any, request: dict[str, Any]) -> tuple[float, dict[str, Any]]:
    """Submit, wait, fetch: (submit to result, s; the summary's runtime_s with the job's
    fan-out totals and ``api_cpu_s``, this process's CPU meanwhile). Submit to result is
    from the POST to the job's end as RQ records it (``ended_at``), plus the GET of the
    result: what a client waiting on the job sees, without the poll interval."""
    from redis import Redis
    from rq.job import Job
    from rq.serializers import JSONSerializer

    cpu = time.process_time()
    started = time.time()
    job_id = client.post("/v1/jobs", json=request).json()["id"]
    poll_until_done(client, job_id)
    job = Job.fetch(job_id, connection=Redis.from_url(REDIS_URL), serializer=JSONSerializer)
    fetch = time.perf_counter()
    summary = client.get(f"/v1/jobs/{job_id}/result?format=summary").json()
    fetch = time.perf_counter() - fetch
    assert job.ended_at is not None
    ended = job.ended_at.replace(tzinfo=datetime.UTC).timestamp()
    took = ended - started + fetch
    return took, {
        **summary["runtime_s"],
        "fanout": job.meta.get("fanout", {}),
        "api_cpu_s": time.process_time() - cpu,
    }


def worker_session(
    count: int, requests: Sequence[dict[str, Any]]
) -> tuple[list[tuple[float, dict[str, Any]]], float, float]:
    """Start ``count`` workers on a queue of their own, run ``requests`` in turn through the
    API (see `queue_run`), stop the workers: the runs, the workers' peak RSS and CPU."""
    from driftfleet.service.app import create_app
    from driftfleet.service.settings import Settings
    from fastapi.testclient import TestClient
    from redis import Redis

    redis = Redis.from_url(REDIS_URL)
    settings = Settings(
        redis_url=REDIS_URL,
        queue_name=f"scale-{uuid.uuid4().hex[:6]}",
        job_timeout_s=JOB_TIMEOUT_S,
    )
    tag = f"{count}-{uuid.uuid4().hex[:4]}"
    procs = start_workers(settings, count, tag)
    runs = []
    try:
        with TestClient(create_app(settings)) as client:
            warm_up(client, settings, redis, count)
            runs = [queue_run(client, req) for req in requests]
    finally:
        rss, cpu = stop_workers(procs, tag)
    return runs, rss, cpu


def section_queue(
    side: int = 1000, targets: int = 40, vehicles: int = 10, counts: Sequence[int] = (1, 2)
) -> str:
    from redis import Redis

    redis = Redis.from_url(REDIS_URL)
    request: dict[str, Any] = {
        "scenario": scale_scenario(side, targets, vehicles),
        "algorithm": "dtaa",
    }
    moved = copy.deepcopy(request)
    for v in moved["scenario"]["vehicles"]:
        v["position"] = [v["position"][0], min(990.0, v["position"][1] + 3.0)]
    lines = [
        f"| run ({side * side:,} cells, any-angle, "
        f"{targets} targets, {vehicles} vehicles) | submit to result (s) | ratio | "
        "peak RSS, workers (MiB) | worker CPU (s) | API + poller CPU (s) | "
        "fields planned | planned again | cache bytes | batches (by other workers) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    # One worker session per cold run (its CPU is then that run's, plus a small warm-up job
    # per worker); the repeats run in a session of their own on the cache the cold run left.
    sessions: list[tuple[int, tuple[tuple[str, dict[str, Any]], ...]]] = []
    for count in counts:
        sessions.append((count, (("cold", request),)))
        if count == 1:
            sessions.append(
                (1, (("identical request", request), ("every vehicle moved 3 m", moved)))
            )
    cold1 = None
    for count, jobs in sessions:
        if jobs[0][0] == "cold":
            redis.flushdb()
        done, rss, cpu = worker_session(count, [req for _, req in jobs])
        runs = [(label, wall, rt) for (label, _), (wall, rt) in zip(jobs, done, strict=True)]
        for label, wall, rt in runs:
            cold1 = cold1 or wall
            ratio = (
                f"{cold1 / wall:.2f}x faster than 1 worker cold"
                if count > counts[0]
                else f"{wall / cold1:.3f}x of cold"
            )
            cpu_text = f"{cpu:.1f}" if len(runs) == 1 else f"{cpu:.1f} (both runs)"
            lines.append(
                f"| {count} worker{'s' if count > 1 else ''}, {label} | {wall:.2f} | "
                f"{ratio} | {rss:.0f} | {cpu_text} | {rt['api_cpu_s']:.1f} | "
                f"{rt['fields_computed']} | "
                f"{rt.get('fields_replanned', 0)} | {rt.get('cache_bytes', 0):,} | "
                f"{rt['fanout'].get('chunks', 0)} ({rt['fanout'].get('remote', 0)}) |"
            )
    redis.flushdb()
    return "\n".join(lines)


def section_large(
    side: int = 1000, targets: int = 500, vehicles: int = 100, speeds: int = 4, workers: int = 2
) -> str:
    """The issue's full size through the queue: a million cells, 500 targets, 100 vehicles of
    4 distinct speeds, on ``workers`` workers (it streams). Its time and the workers' peak
    RSS; no baseline is run (one worker would take twice as long), the ratio is against the
    job's own field count."""
    from driftfleet.service.app import create_app
    from driftfleet.service.settings import Settings
    from fastapi.testclient import TestClient
    from redis import Redis

    redis = Redis.from_url(REDIS_URL)
    request = {"scenario": scale_scenario(side, targets, vehicles, speeds), "algorithm": "dtaa"}
    redis.flushdb()
    settings = Settings(
        redis_url=REDIS_URL, queue_name=f"scale-{uuid.uuid4().hex[:6]}", job_timeout_s=JOB_TIMEOUT_S
    )
    tag = f"large-{uuid.uuid4().hex[:4]}"
    procs = start_workers(settings, workers, tag)
    try:
        with TestClient(create_app(settings)) as client:
            warm_up(client, settings, redis, workers)
            wall, rt = queue_run(client, request)
    finally:
        rss, cpu = stop_workers(procs, tag)
    redis.flushdb()
    searches = rt["fields_computed"] + rt.get("fields_replanned", 0)
    return "\n".join(
        [
            "| run | cells | targets | vehicles | speeds | submit to result (s) | peak RSS, "
            "workers (MiB) | worker CPU (s) | fields planned | planned again | CPU s per field "
            "search | cache bytes |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
            f"| {workers} workers, cold | {side * side:,} | {targets} | {vehicles} | {speeds} | "
            f"{wall:.1f} | {rss:.0f} | {cpu:.0f} | {rt['fields_computed']} | "
            f"{rt.get('fields_replanned', 0)} | {cpu / max(1, searches):.2f} | "
            f"{rt.get('cache_bytes', 0):,} |",
        ]
    )


def section_assignment(ga: bool = True) -> str:
    from driftfleet.workers.assignment import solve

    from tests.assignment.instances import random_problem

    problem = random_problem(500, 100, n_caps=1, seed=0)
    lines = [
        "| algorithm (n500 m100, 1 capability) | time (s) | time / dtaa | q |",
        "|---|---:|---:|---:|",
    ]
    base = None
    for name in ("dtaa", "greedy", "hgs") + (("ga",) if ga else ()):
        started = time.perf_counter()
        sol = solve(problem, name)
        took = time.perf_counter() - started
        base = base or took
        label = {"hgs": "hgs (2 s default)", "ga": "ga (paper settings, the defaults)"}
        lines.append(f"| {label.get(name, name)} | {took:.3f} | {took / base:.1f} | {sol.q:.4f} |")
    return "\n".join(lines)


def section_fanout(side: int = 1000, targets: int = 40, vehicles: int = 10, pairs: int = 3) -> str:
    """1 worker against 2 on the same cold job, run by run, not only its median: 1, 2, 1,
    2, ..., 1 workers in turn (each session flushes the cache and starts its own workers).
    Each 2-worker run is compared with the mean of the 1-worker runs just before and just
    after it, so that the machine's speed drifting over a run's minute (several per cent on
    a shared host) cancels to first order; the ratio against the run before alone is shown
    too."""
    from redis import Redis

    redis = Redis.from_url(REDIS_URL)
    request: dict[str, Any] = {
        "scenario": scale_scenario(side, targets, vehicles),
        "algorithm": "dtaa",
    }
    lines = [
        f"| run ({side * side:,} cells, any-angle, {targets} targets, {vehicles} vehicles) | "
        "1 worker before (s) | 2 workers (s) | 1 worker after (s) | speed-up (against the "
        "mean of before and after) | against before only | batches (by the other worker) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]

    def run(count: int) -> tuple[float, dict[str, Any]]:
        redis.flushdb()
        [(wall, rt)], _, _ = worker_session(count, [request])
        return wall, rt

    ratios = []
    one, _ = run(1)
    for r in range(pairs):
        two, rt = run(2)
        after, _ = run(1)
        ratios.append((one + after) / 2 / two)
        batches = f"{rt['fanout'].get('chunks', 0)} ({rt['fanout'].get('remote', 0)})"
        lines.append(
            f"| {r + 1} | {one:.2f} | {two:.2f} | {after:.2f} | {ratios[-1]:.2f}x | "
            f"{one / two:.2f}x | {batches} |"
        )
        one = after
    redis.flushdb()
    lines.append("")
    lines.append(
        f"Speed-up of 2 workers over 1: worst {min(ratios):.2f}x, "
        f"median {sorted(ratios)[len(ratios) // 2]:.2f}x, best {max(ratios):.2f}x."
    )
    return "\n".join(lines)


SECTIONS = {
    "cells": section_cells,
    "targets": section_targets,
    "memory": section_memory,
    "queue": section_queue,
    "fanout": section_fanout,
    "assignment": section_assignment,
    "large": section_large,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--section",
        action="append",
        choices=sorted(SECTIONS),
        help="run only these sections (repeatable; default all)",
    )
    parser.add_argument(
        "--queue-side",
        type=int,
        default=1000,
        help="cells per side of the queue section's grid (smoke: 200)",
    )
    parser.add_argument("--queue-targets", type=int, default=40)
    parser.add_argument("--queue-vehicles", type=int, default=10)
    parser.add_argument(
        "--queue-workers",
        type=int,
        action="append",
        help="worker counts to run (repeatable; default 1 and 2)",
    )
    parser.add_argument(
        "--fanout-pairs",
        type=int,
        default=3,
        help="2-worker runs of the fanout section (each between two 1-worker runs)",
    )
    args = parser.parse_args(argv)
    SECTIONS["fanout"] = lambda: section_fanout(
        args.queue_side, args.queue_targets, args.queue_vehicles, args.fanout_pairs
    )
    SECTIONS["queue"] = lambda: section_queue(
        args.queue_side,
        args.queue_targets,
        args.queue_vehicles,
        tuple(args.queue_workers or (1, 2)),
    )
    out = []
    # "large" (the full 1 M x 500 x 4-speed job, ~15 min on 2 cores) runs only when asked.
    for name in args.section or [name for name in SECTIONS if name != "large"]:
        started = time.perf_counter()
        table = SECTIONS[name]()
        took = time.perf_counter() - started
        block = f"### {name} ({took:.0f} s)\n\n{table}\n"
        print(block, flush=True)
        out.append(block)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with RESULTS.open("a") as f:
        f.write(
            f"<!-- python -m benchmarks.bench_scale {' '.join(argv or sys.argv[1:])}, "
            f"{time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores -->\n"
        )
        f.write("\n".join(out) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
