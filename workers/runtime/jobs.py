"""RQ entry points: JSON-able dict in, JSON-able dict out (RQ's JSON serializer, never pickle).

`solve` is the job the API enqueues; `plan_batches` is the helper job a large cost matrix
fans out into. `solve`'s body, `execute`, is also what the embedded executor and the CLI
call.

Outcome convention: a job whose *input* is at fault (a position in an obstacle, an unreachable
demand, a disconnected network...) returns ``{"error": {code, message, path}}`` instead of
raising, so RQ does not retry what will fail the same way again; the API reports it as
``failed`` with that error. Crashes, timeouts and dead workers are RQ failures and are retried.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from driftfleet.schemas.jobs import JobRequest
from driftfleet.schemas.scenario import PlanningInputs
from driftfleet.workers.errors import MissionError
from driftfleet.workers.geo import world
from driftfleet.workers.geo.datasets import RedisDatasets
from driftfleet.workers.pipeline import Context, cache, invalid_input, solve_request
from driftfleet.workers.pipeline.batches import plan_items
from driftfleet.workers.pipeline.graphs import build_graph_cached, has_graph
from driftfleet.workers.runtime.cancels import JobCanceledError, is_canceled
from pydantic import ValidationError

PROGRESS_MIN_INTERVAL_S = 0.25
"""Least time between two progress writes to Redis, so a fast loop does not flood it."""


def execute(payload: dict[str, Any] | str, ctx: Context) -> dict[str, Any]:
    """Validate, solve and map errors to the outcome convention above. The payload is a
    JobRequest's wire dict or its JSON text (the API enqueues the text it validated, so that
    nothing large is parsed or serialised on its event loop)."""
    try:
        if isinstance(payload, str):
            request = JobRequest.model_validate_json(payload)
        else:
            request = JobRequest.model_validate(payload)
        return {"result": solve_request(request, ctx)}
    except ValidationError as exc:
        return {"error": invalid_input(exc).to_dict()}
    except MissionError as exc:
        return {"error": exc.in_request().to_dict()}


def throttled(write: Callable[[float], None]) -> Callable[[float], None]:
    """A progress callback that writes at most every PROGRESS_MIN_INTERVAL_S (and at 1.0)."""
    last = [0.0]

    def report(fraction: float) -> None:
        now = time.monotonic()
        if fraction >= 1.0 or now - last[0] >= PROGRESS_MIN_INTERVAL_S:
            last[0] = now
            write(min(1.0, max(0.0, float(fraction))))

    return report


def cache_store(job: Any, settings: Any) -> cache.RedisStore:
    """The field cache: its own Redis when ``DRIFTFLEET_CACHE_REDIS_URL`` is set (so the
    queue's Redis can run noeviction while the cache runs allkeys-lru), else the queue's."""
    if settings.cache_redis_url:
        from redis import Redis
        from redis.backoff import NoBackoff
        from redis.retry import Retry

        # Fail fast: a cache that does not answer at once is a miss, not a reason to wait.
        connection = Redis.from_url(
            settings.cache_redis_url,
            socket_connect_timeout=settings.redis_timeout_s,
            socket_timeout=settings.redis_timeout_s,
            retry=Retry(NoBackoff(), 0),
        )
        return cache.RedisStore(connection, settings.cache_ttl_s)
    return cache.RedisStore(job.connection, ttl_s=settings.cache_ttl_s)


def rq_context(job: Any) -> Context:
    """Context of a job running in an RQ worker: Redis cache, progress in job.meta, fan-out;
    a progress report of a canceled job raises JobCanceledError (workers.runtime.cancels)."""
    from driftfleet.workers.runtime.fanout import RQFanout
    from driftfleet.workers.runtime.settings import get_worker_settings

    def write(fraction: float) -> None:
        if is_canceled(job.connection, job.origin, job.id):
            raise JobCanceledError(job.id)
        job.meta["progress"] = fraction
        job.save_meta()

    settings = get_worker_settings()
    store = cache_store(job, settings)
    return Context(
        store=store,
        datasets=RedisDatasets(job.connection),
        progress=throttled(write),
        fanout=RQFanout(job, store, settings),
        fields_in_memory_bytes=settings.fields_in_memory_bytes,
    )


def solve(payload: dict[str, Any] | str) -> dict[str, Any]:
    """RQ job: solve one JobRequest (dict or JSON text)."""
    from rq import get_current_job

    job = get_current_job()
    assert job is not None, "workers.jobs.solve runs inside an RQ worker"
    # Canceled after a worker took it off the queue: never start (nor serve a result).
    canceled = {"canceled": True, "error": {"code": "canceled", "message": "job canceled"}}
    if is_canceled(job.connection, job.origin, job.id):
        return canceled
    try:
        return execute(payload, rq_context(job))
    except JobCanceledError:
        return canceled


def plan_batches(payload: dict[str, Any]) -> dict[str, Any]:
    """RQ helper job of a fan-out: take batches off the parent's list until it is empty, and
    leave each batch's outputs (see `pipeline.plan_items`) in the cache. The graph is loaded
    once, and only if there is a batch left to plan.

    payload: ``{"planning": <region/grid/field/obstacles wire dicts>, "speed": s,
    "task": {...}, "batches": [[item, ...], ...], "todo": <Redis list of batch indices>}``.
    """
    from driftfleet.workers.runtime.fanout import drop_queued_helpers, parent_ended, pop_batches
    from driftfleet.workers.runtime.settings import get_worker_settings
    from rq import get_current_job

    job = get_current_job()
    assert job is not None
    todo = payload["todo"]
    ended = parent_ended(job)
    if ended is not None:
        # Orphaned (see workers.fanout): plan nothing, take the queued siblings and the list
        # along, and leave no record (a result TTL of 0 deletes the job as soon as it returns).
        dropped = drop_queued_helpers(job, todo)
        job.connection.delete(todo)
        job.result_ttl = 0
        return {"skipped": f"parent job is {ended}", "dropped_siblings": dropped}
    store = cache_store(job, get_worker_settings())
    inputs, speed = payload["planning"], float(payload["speed"])
    gkey = cache.graph_key(inputs, speed)
    inherited = has_graph(gkey)  # loaded by this worker process (`preload_planner`)
    graph = None
    done = 0
    for b in pop_batches(job.connection, todo):
        if graph is None:
            graph = _planner_of(job, inputs, speed, store)
        plan_items(graph, gkey, payload["batches"][b], payload["task"], store)
        done += 1
        ended = parent_ended(job)
        if ended is not None:  # the parent died meanwhile: nobody needs the rest
            job.connection.delete(todo)
            return {
                "batches": done,
                "stopped": f"parent job is {ended}",
                "graph_inherited": inherited,
            }
    return {"batches": done, "graph_inherited": inherited}


def _planner_of(job: Any, inputs: dict[str, Any], speed: float, store: cache.Store) -> Any:
    spec = world.planning_spec(PlanningInputs.model_validate(inputs), RedisDatasets(job.connection))
    graph, _ = build_graph_cached(inputs, spec, speed, store)
    return graph


def preload_planner(job: Any) -> bool:
    """Run by the worker process before it forks the work-horse of a job: for a fan-out
    helper, load its planner (any-angle raster, or stencil graph from the cache) into the
    process's one-graph cache, so that this and every later helper job the worker runs on the
    same graph inherit it through the fork: built or decoded once per worker process, not
    once per job. Whether it loaded one; never raises (the job then fails on its own)."""
    if not str(job.func_name).endswith(".plan_batches"):
        return False
    try:
        from driftfleet.workers.runtime.settings import get_worker_settings

        payload = job.args[0]
        inputs, speed = payload["planning"], float(payload["speed"])
        if has_graph(cache.graph_key(inputs, speed)):
            return False
        _planner_of(job, inputs, speed, cache_store(job, get_worker_settings()))
        return True
    except Exception:
        return False
