"""The queue path against a real Redis and real RQ workers (in-process and as processes)."""

from __future__ import annotations

import copy
import time
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.workers.pipeline import Context
from driftfleet.workers.runtime.jobs import execute
from driftfleet.workers.runtime.rq_worker import PromptSimpleWorker
from fastapi.testclient import TestClient
from rq import Queue
from rq.serializers import JSONSerializer

from tests.geojson_check import assert_valid_result
from tests.helpers.processes import start_worker, stop, wait_status
from tests.helpers.scenarios import small_scenario


def burst(settings: Any, connection: Any) -> None:
    queue = Queue(settings.queue_name, connection=connection, serializer=JSONSerializer)
    PromptSimpleWorker([queue], connection=connection, serializer=JSONSerializer).work(burst=True)


def run_burst(client: TestClient, settings: Any, redis_conn: Any, request: dict) -> dict:
    job = client.post("/v1/jobs", json=request)
    assert job.status_code == 202, job.text
    job_id = job.json()["id"]
    assert client.get(f"/v1/jobs/{job_id}").json()["status"] == "queued"
    burst(settings, redis_conn)
    status = wait_status(client, job_id, timeout=5)
    assert status["status"] == "succeeded", status
    return client.get(f"/v1/jobs/{job_id}/result").json()


def same_solution(a: dict, b: dict) -> None:
    assert a["features"] == b["features"]
    for key in ("objective", "lower_bound", "paper_lower_bound", "q", "paper_q", "routes"):
        assert a["summary"][key] == b["summary"][key], key


def test_simple_worker_burst_equals_in_process(rq_settings: Any, redis_conn: Any) -> None:
    request = {"scenario": small_scenario(), "algorithm": "dtaa", "seed": 0}
    with TestClient(create_app(rq_settings)) as client:
        assert client.get("/v1/health").json() == {
            "status": "ok",
            "queue": "rq",
            "redis": "ok",
            "version": client.get("/v1/health").json()["version"],
        }
        fc = run_burst(client, rq_settings, redis_conn, request)
    assert_valid_result(fc, request["scenario"])
    same_solution(fc, execute(request, Context())["result"])


def test_real_worker_process(rq_settings: Any, redis_conn: Any, worker: Any) -> None:
    request = {
        "scenario": small_scenario(),
        "algorithm": "ga",
        "seed": 7,
        "options": {"generations": 40},
    }
    with TestClient(create_app(rq_settings)) as client:
        job_id = client.post("/v1/jobs", json=request).json()["id"]
        status = wait_status(client, job_id, timeout=60)
        assert status["status"] == "succeeded", status
        fc = client.get(f"/v1/jobs/{job_id}/result").json()
    same_solution(fc, execute(request, Context())["result"])


def test_cache_repeat_and_moved_vehicle(rq_settings: Any, redis_conn: Any) -> None:
    scenario = small_scenario()
    profiles = len({v["speed"] for v in scenario["vehicles"]})
    n, m = len(scenario["targets"]), len(scenario["vehicles"])
    fields = n * profiles + m  # every target's at every speed, each vehicle's forward one
    with TestClient(create_app(rq_settings)) as client:
        cold = run_burst(client, rq_settings, redis_conn, {"scenario": scenario})
        assert cold["summary"]["runtime_s"]["cache_hit"] is False
        assert cold["summary"]["runtime_s"]["fields_computed"] == fields

        again = run_burst(client, rq_settings, redis_conn, {"scenario": scenario})
        rt = again["summary"]["runtime_s"]
        assert rt["cache_hit"] is True and rt["fields_computed"] == 0
        assert rt["fields_reused"] == fields
        same_solution(again, cold)

        moved = copy.deepcopy(scenario)
        moved["vehicles"][0]["position"] = [150, 50]
        fc = run_burst(client, rq_settings, redis_conn, {"scenario": moved})
        rt = fc["summary"]["runtime_s"]
        # One forward search, out of the moved vehicle's new start; the rest is reused.
        assert rt["fields_computed"] == 1 and rt["fields_reused"] == fields - 1
        # The moved vehicle's route starts where it now is, and matches a cold solve.
        same_solution(fc, execute({"scenario": moved}, Context())["result"])

        shifted = copy.deepcopy(scenario)
        shifted["targets"][0]["position"] = [210, 790]
        rt = run_burst(client, rq_settings, redis_conn, {"scenario": shifted})["summary"][
            "runtime_s"
        ]
        assert rt["fields_computed"] == profiles  # only the moved target, once per speed
        assert rt["fields_reused"] == fields - profiles


def wait_for_workers(settings: Any, connection: Any, count: int, timeout: float = 60) -> None:
    """Block until ``count`` workers listen on the settings' queue (they import numpy, scipy
    and PyVRP before registering, which takes a while on a busy machine)."""
    from rq import Worker

    queue = Queue(settings.queue_name, connection=connection, serializer=JSONSerializer)
    deadline = time.monotonic() + timeout
    while Worker.count(queue=queue) < count:
        assert time.monotonic() < deadline, "workers did not register"
        time.sleep(0.05)


def fanout_scenario() -> dict:
    scenario = small_scenario()
    scenario["grid"] = {"cell_size": 5, "stencil": 16}  # batches long enough to share
    for v in scenario["vehicles"]:
        v["speed"] = 1.0
    extra = [[100 + 80 * i, 900 - 70 * i] for i in range(10)]
    scenario["targets"] += [
        {"id": f"X{i}", "position": p, "demands": ["A"]} for i, p in enumerate(extra)
    ]
    return scenario


@pytest.mark.slow
@pytest.mark.parametrize("budget", ["268435456", "0"], ids=["fields-kept", "streaming"])
def test_fanout_two_workers_equals_one(rq_settings: Any, redis_conn: Any, budget: str) -> None:
    # Streaming (no field kept): the helpers leave matrix columns, then plan the legs' fields
    # again and leave the legs; the result must not depend on who planned what.
    settings = rq_settings.model_copy(update={"fanout_min_cells": 1, "fanout_chunk_targets": 2})
    request = {"scenario": fanout_scenario(), "algorithm": "dtaa"}
    results, fanouts = [], []
    for workers in (1, 2):
        redis_conn.flushdb()  # cold cache each time
        procs = [
            start_worker(settings, f"fan-{workers}-{i}", DRIFTFLEET_FIELDS_IN_MEMORY_BYTES=budget)
            for i in range(workers)
        ]
        try:
            wait_for_workers(settings, redis_conn, workers)
            with TestClient(create_app(settings)) as client:
                job_id = client.post("/v1/jobs", json=request).json()["id"]
                status = wait_status(client, job_id, timeout=120)
                assert status["status"] == "succeeded", status
                results.append(client.get(f"/v1/jobs/{job_id}/result").json())
            from rq.job import Job

            fanouts.append(
                Job.fetch(job_id, connection=redis_conn, serializer=JSONSerializer).meta["fanout"]
            )
        finally:
            for p in procs:
                stop(p)
    n, m = len(request["scenario"]["targets"]), len(request["scenario"]["vehicles"])
    # Alone: batches of fanout_chunk_targets, all planned by the parent: the matrix (every
    # target's field and every vehicle's forward field, one speed), then, streaming, the
    # legs' fields again; with another worker: smaller batches, one helper per phase.
    phases = 2 if budget == "0" else 1
    legs = results[0]["summary"]["runtime_s"]["fields_replanned"]
    assert (legs > 0) == (budget == "0")
    chunks = -(-(n + m) // 2) + -(-legs // 2)
    assert fanouts[0] == {"chunks": chunks, "remote": 0, "helpers": 0}
    assert fanouts[1]["chunks"] >= fanouts[0]["chunks"]
    assert fanouts[1]["helpers"] == phases and fanouts[1]["remote"] >= 1
    rt = results[1]["summary"]["runtime_s"]
    assert (rt["fields_replanned"] > 0) == (budget == "0")
    same_solution(results[0], results[1])
    same_solution(results[1], execute(request, Context())["result"])


def test_progress_is_reported_while_running(rq_settings: Any, redis_conn: Any, worker: Any) -> None:
    from driftfleet.paper.scenarios import paper_scenario

    request = {
        "scenario": paper_scenario(50, 1, 0),
        "algorithm": "ga",
        "seed": 1,
        "options": {"generations": 2000},
    }
    seen: list[float] = []
    with TestClient(create_app(rq_settings)) as client:
        job_id = client.post("/v1/jobs", json=request).json()["id"]
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            body = client.get(f"/v1/jobs/{job_id}").json()
            if body["status"] == "running":
                seen.append(body["progress"])
            if body["status"] in ("succeeded", "failed"):
                break
            time.sleep(0.05)
    assert body["status"] == "succeeded", body
    assert any(0.5 < p < 1.0 for p in seen), seen  # GA generations, after the cost matrix
    assert seen == sorted(seen)


def test_map_of_an_rq_job_draws_its_stored_request(rq_settings: Any, redis_conn: Any) -> None:
    # The RQ backend reads the scenario back from the job's arguments in Redis.
    with TestClient(create_app(rq_settings)) as client:
        job = client.post("/v1/jobs", json={"scenario": small_scenario()}).json()
        assert client.get(f"/v1/jobs/{job['id']}/map").status_code == 409  # still queued
        burst(rq_settings, redis_conn)
        assert wait_status(client, job["id"], timeout=5)["status"] == "succeeded"
        r = client.get(f"/v1/jobs/{job['id']}/map")
        assert r.status_code == 200 and "text/html" in r.headers["content-type"]
        assert '"obstacles":[[[[400' in r.text and '"vehicle":"V3"' in r.text


@pytest.mark.slow
def test_a_failing_fanned_out_job_leaves_no_batches(rq_settings: Any, redis_conn: Any) -> None:
    # A vehicle inside the obstacle: the parent fails at its first batch, and must not leave
    # the batch list behind for the helper to plan the whole matrix for nothing.
    settings = rq_settings.model_copy(update={"fanout_min_cells": 1, "fanout_chunk_targets": 1})
    scenario = fanout_scenario()
    scenario["vehicles"][0]["position"] = [410, 400]
    procs = [start_worker(settings, f"fail-{i}") for i in range(2)]
    try:
        wait_for_workers(settings, redis_conn, 2)
        with TestClient(create_app(settings)) as client:
            job_id = client.post("/v1/jobs", json={"scenario": scenario}).json()["id"]
            status = wait_status(client, job_id, timeout=120)
        assert status["status"] == "failed", status
        assert status["error"]["path"][-3:] == ["vehicles", 0, "position"]
        assert not list(redis_conn.scan_iter(match="driftfleet:fanout:*"))
    finally:
        for p in procs:
            stop(p)
