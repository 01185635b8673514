"""The same header limits where a worker reads the dataset a job names (issue 24, attack 2):
a bomb hidden as extra variables beside a small valid pair, and named by the job's
``field.u``/``field.v``, took a worker +3 GB. Uploads refuse such a file now, so it is stored
in Redis directly, as a version without the limits would have stored it; a real worker (the
simple kind, so the job runs in the process whose memory is measured) fails the job from the
header within seconds, naming ``field.u``."""

from __future__ import annotations

import time
import uuid
from pathlib import Path
from typing import Any

import httpx

from tests.conftest import start_worker, stop, wait_status
from tests.integration.test_rq_jobs import wait_for_workers
from tests.robustness.server import serve
from tests.robustness.test_dataset_attacks import GROWTH_MIB, bomb, written


def peak_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmHWM")


def test_job_naming_a_hidden_bomb_fails_from_the_header(rq_settings: Any, redis_conn: Any) -> None:
    from driftfleet.workers.geo.datasets import RedisDatasets, dataset_id

    data = written(lambda p: bomb(p, hidden=True))
    found = dataset_id(data)
    meta = {
        "id": found,
        "u": "uo",
        "v": "vo",
        "bounds": [10.0, 10.0, 11.0, 11.0],
        "shape": [5, 6],
        "times": [],
        "depths": [],
        "bytes": len(data),
    }
    RedisDatasets(redis_conn).put(found, data, meta, None)
    worker = start_worker(rq_settings, f"bomb-{uuid.uuid4().hex[:6]}", "--simple")
    try:
        wait_for_workers(rq_settings, redis_conn, 1)
        scenario = {
            "crs": "EPSG:4326",
            "region": {"x_min": 10.1, "y_min": 10.1, "x_max": 10.9, "y_max": 10.9},
            "grid": {"cell_size": 5000, "stencil": 16},
            "field": {"kind": "dataset", "id": found, "u": "bomb_u", "v": "bomb_v"},
            "targets": [{"id": "T1", "position": [10.5, 10.5], "demands": ["s"]}],
            "vehicles": [{"id": "V1", "position": [10.2, 10.2], "capability": "s", "speed": 1}],
        }
        with serve(rq_settings) as (url, _), httpx.Client(base_url=url, timeout=30) as client:
            before = peak_mib(worker.pid)
            started = time.monotonic()
            r = client.post("/v1/jobs", json={"scenario": scenario, "algorithm": "greedy"})
            assert r.status_code == 202, r.text
            # Refused from the header: seconds (a first job in a fresh worker imports the
            # pipeline); reading the bomb would take a minute and 3 GB.
            status = wait_status(client, r.json()["id"], timeout=30)
            took = time.monotonic() - started
        growth = peak_mib(worker.pid) - before
    finally:
        stop(worker)
    print(f"\nhidden bomb named by field.u: {status['status']} in {took:.1f} s, +{growth:.0f} MiB")
    assert status["status"] == "failed", status
    assert status["error"]["code"] == "dataset_too_large", status
    assert status["error"]["path"] == ["scenario", "field", "u"], status
    assert growth < GROWTH_MIB
