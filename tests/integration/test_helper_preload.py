"""Fan-out helpers get their planner from their worker process, loaded once before the fork
(`jobs.preload_planner`), not built (or, stencil, decoded) again by every work-horse."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers.pipeline import cache, mission_of
from driftfleet.workers.pipeline.convert import planning_inputs
from driftfleet.workers.pipeline.graphs import clear_graphs, has_graph
from driftfleet.workers.runtime.jobs import preload_planner
from rq import Queue
from rq.serializers import JSONSerializer

from tests.helpers.processes import start_worker, stop
from tests.helpers.scenarios import small_scenario

HELPER = "driftfleet.workers.runtime.jobs.plan_batches"


def _helper_payload(redis_conn: Any, planner: str, h: int) -> tuple[dict[str, Any], str]:
    """A parentless helper job's payload: one batch (one target's column) on its own list;
    and the store key the batch leaves."""
    scenario = Scenario.model_validate(
        small_scenario(grid={"cell_size": 20, "stencil": 16, "planner": planner})
    )
    points = mission_of(scenario).targets
    todo = f"driftfleet:fanout:preload-test-{planner}-{h}"
    redis_conn.rpush(todo, 0)
    key = f"preload-test-{planner}-{h}"
    task = {"keep_fields": False, "sources": points.tolist()}
    batch = [{"point": points[h].tolist(), "key": key, "direction": "to"}]
    payload = {
        "planning": planning_inputs(scenario),
        "speed": 1.0,
        "task": task,
        "batches": [batch],
        "todo": todo,
    }
    return payload, cache.column_key(key, cache.sources_digest(points))


@pytest.mark.parametrize("planner", ["anyangle", "stencil"])
def test_every_helper_job_of_a_worker_inherits_its_planner(
    rq_settings: Any, redis_conn: Any, planner: str
) -> None:
    queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
    jobs, outputs = [], []
    for h in range(3):
        payload, output = _helper_payload(redis_conn, planner, h)
        jobs.append(queue.enqueue_call(HELPER, args=(payload,), result_ttl=600))
        outputs.append(output)
    worker = start_worker(rq_settings, f"preload-{planner}", "--burst")  # a forking worker
    try:
        assert worker.wait(120) == 0
    finally:
        stop(worker)
    for job in jobs:
        job.refresh()
        assert job.return_value() == {"batches": 1, "graph_inherited": True}
    store = cache.RedisStore(redis_conn)
    assert store.contains_all(outputs)
    (column,) = store.get_many(outputs[:1])
    assert column is not None and np.isfinite(cache.decode_arrays(column)["times"]).all()


def test_preload_loads_a_helpers_planner_once_and_ignores_other_jobs(
    rq_settings: Any, redis_conn: Any
) -> None:
    queue = Queue(rq_settings.queue_name, connection=redis_conn, serializer=JSONSerializer)
    payload, _ = _helper_payload(redis_conn, "anyangle", 0)
    helper = queue.enqueue_call(HELPER, args=(payload,))
    key = cache.graph_key(payload["planning"], 1.0)
    clear_graphs()  # this test process may hold it from an earlier test
    assert preload_planner(helper) is True and has_graph(key)
    assert preload_planner(helper) is False and has_graph(key)  # already held
    solve = queue.enqueue_call("driftfleet.workers.runtime.jobs.solve", args=("{}",))
    assert preload_planner(solve) is False
    broken = queue.enqueue_call(HELPER, args=({"planning": {}, "speed": 1.0},))
    assert preload_planner(broken) is False  # the work-horse fails it properly instead
