"""A dataset uploaded to the API reaches RQ workers in other processes through Redis, fan-out
chunk jobs included, and plans exactly as in-process."""

from __future__ import annotations

import json
import uuid
from typing import Any

from driftfleet.service.app import create_app
from driftfleet.workers.pipeline import Context
from driftfleet.workers.runtime.jobs import execute
from fastapi.testclient import TestClient

from tests.conftest import start_worker, stop, wait_status
from tests.geo.helpers import cmems_bytes, scenario_with, store_with


def test_dataset_upload_and_job_through_real_workers(rq_settings: Any, redis_conn: Any) -> None:
    # Small fan-out thresholds: the parent job splits its fields into chunk jobs, which the
    # second worker process takes, reading the dataset from Redis on its own.
    settings = rq_settings.model_copy(update={"fanout_min_cells": 1000, "fanout_chunk_targets": 2})
    data = cmems_bytes()
    workers = [start_worker(settings, f"geo-{uuid.uuid4().hex[:6]}") for _ in range(2)]
    try:
        with TestClient(create_app(settings)) as client:
            upload = client.post(
                "/v1/datasets", content=data, headers={"Content-Type": "application/x-netcdf"}
            )
            assert upload.status_code == 201, upload.text
            dataset_id = upload.json()["id"]
            assert redis_conn.get(f"driftfleet:dataset:{dataset_id}") == data
            request = {"scenario": scenario_with(dataset_id), "algorithm": "dtaa", "seed": 0}
            job = client.post("/v1/jobs", json=request).json()
            status = wait_status(client, job["id"], timeout=90)
            assert status["status"] == "succeeded", status
            fc = client.get(f"/v1/jobs/{job['id']}/result").json()
            from rq.job import Job
            from rq.serializers import JSONSerializer

            parent = Job.fetch(job["id"], connection=redis_conn, serializer=JSONSerializer)
            assert parent.meta["fanout"]["chunks"] >= 2, parent.meta
            assert client.get(f"/v1/datasets/{dataset_id}").status_code == 200
            # The map reads the dataset back through the RQ backend's store (Redis): the
            # currents and the land are drawn.
            page = client.get(f"/v1/jobs/{job['id']}/map").text
            layers = json.loads(page.split('id="map-data">', 1)[1].split("</script>", 1)[0])
            assert layers["field"] is not None and len(layers["field"]["points"]) > 100
            assert layers["land"] and layers["land_is"] == "obstacle"
    finally:
        for worker in workers:
            stop(worker)
    assert fc["summary"]["crs"] == "EPSG:4326"
    store, _ = store_with(data)
    local = execute(request, Context(datasets=store))["result"]
    assert fc["features"] == local["features"]
    assert fc["summary"]["routes"] == local["summary"]["routes"]


def test_chunk_job_reads_the_dataset_from_redis(rq_settings: Any, redis_conn: Any) -> None:
    """The fan-out helper job alone, on a real worker: it finds the dataset in Redis and
    leaves the matrix columns (and fields) of its batches in the cache."""
    from driftfleet.schemas.scenario import Scenario
    from driftfleet.workers.geo.datasets import RedisDatasets
    from driftfleet.workers.pipeline import cache, mission_of
    from driftfleet.workers.pipeline.convert import planning_inputs
    from driftfleet.workers.pipeline.graphs import clear_graphs
    from driftfleet.workers.runtime.rq_worker import PromptSimpleWorker
    from rq import Queue
    from rq.serializers import JSONSerializer

    data = cmems_bytes()
    _store, (dataset_id,) = store_with(data)
    RedisDatasets(redis_conn).put(dataset_id, data, {"id": dataset_id}, None)
    scenario = Scenario.model_validate(scenario_with(dataset_id))
    inputs = planning_inputs(scenario)
    mission = mission_of(scenario, _store)
    points = mission.targets[:2]
    sources = mission.vehicles
    keys = [cache.field_key(cache.graph_key(inputs, 1.5), p) for p in points]
    todo = "driftfleet:fanout:test:batches"
    redis_conn.rpush(todo, 0, 1)
    queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
    job = queue.enqueue_call(
        "driftfleet.workers.runtime.jobs.plan_batches",
        args=(
            {
                "planning": inputs,
                "speed": 1.5,
                "todo": todo,
                "task": {"sources": sources.tolist(), "keep_fields": True},
                "batches": [
                    [{"point": p.tolist(), "key": k}] for p, k in zip(points, keys, strict=True)
                ],
            },
        ),
    )
    clear_graphs()  # this test process may hold the graph from an earlier test
    PromptSimpleWorker([queue], connection=redis_conn, serializer=JSONSerializer).work(burst=True)
    job.refresh()
    # A simple (non-forking) worker runs the job in its own process: no preload, it builds.
    assert job.return_value() == {"batches": 2, "graph_inherited": False}, job.latest_result()
    digest = cache.sources_digest(sources)
    assert cache.RedisStore(redis_conn).contains_all(
        keys + [cache.column_key(k, digest) for k in keys]
    )
