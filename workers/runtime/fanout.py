"""Fan a large cost matrix (and a streaming job's legs) out over RQ workers, so several
workers, on several machines, share one job.

The parent job cuts its targets into batches, pushes their indices onto a Redis list and
enqueues one *helper* job per other worker listening on the queue (at the front). Every
participant, the parent included, pops batch indices off that list (an atomic LPOP) until it
is empty: the batches balance themselves over whoever is fastest, and a helper loads the
graph once for all the batches it takes, not once per batch. The parent then takes back the
helpers nobody has started (an atomic LREM), waits for the running ones (until they ended, or
until every batch they took has its outputs in the store: a helper that is only returning is
not waited for, and its record expires with its result TTL), and plans itself any batch whose
outputs are not in the store (a helper that died or whose entries were evicted).
So one worker alone never waits on itself, and since every field is planned independently
from the same graph the result is identical however the batches land.

A helper is only worth running while its parent runs. A parent that fails (an exception, its
timeout) deletes the batch list and removes its queued helpers on the way out; one that
cannot (its worker was SIGKILLed) leaves them, so a helper checks its parent (`parent_ended`)
before it starts and after every batch: once the parent is no longer running (failed,
canceled, timed out, gone, or queued again for a retry that fans out anew) it plans nothing
more, deletes the list, and a helper that had not started also removes its queued siblings
(`drop_queued_helpers`) and itself. A batch under way when the parent dies still finishes.
"""

from __future__ import annotations

import contextlib
import math
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import Item

POLL_INTERVAL_S = 0.02
MAX_POLL_INTERVAL_S = 0.1
DEADLINE_SHARE = 0.9
"""Part of the job timeout after which the parent plans unfinished batches itself."""
CHUNK_TTL_S = 3600
"""Helper jobs and batch lists nobody ran expire instead of lingering in a noeviction Redis."""
BATCHES_PREFIX = "driftfleet:fanout:"
BATCHES_PER_WORKER = 32


def _batches(items: list[Item], size: int) -> list[list[Item]]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def free_cells_upper_bound(inputs: dict[str, Any]) -> int:
    from driftfleet.schemas.scenario import Region, metric_bounds

    from driftfleet import limits

    # A geographic region is in degrees: count cells over its projected box in metres.
    x0, y0, x1, y1 = metric_bounds(inputs.get("crs", "local"), Region(**inputs["region"]))
    ny, nx = limits.grid_shape(x1 - x0, y1 - y0, inputs["grid"]["cell_size"])
    return ny * nx


class RQFanout:
    """`pipeline.Fanout` on an RQ queue; small matrices are planned locally."""

    def __init__(self, job: Any, store: cache.Store, settings: Any) -> None:
        self.job = job
        self.store = store
        self.settings = settings

    def _statuses(self, jobs: Sequence[Any]) -> list[Any]:
        """Every helper's status in one round trip (None for a vanished record)."""
        from rq.job import JobStatus

        with self.job.connection.pipeline() as pipe:
            for job in jobs:
                pipe.hget(job.key, "status")
            raw = pipe.execute()
        return [JobStatus(v.decode()) if v else None for v in raw]

    def _other_workers(self, queue: Any) -> int:
        from rq import Worker

        return max(0, Worker.count(queue=queue) - 1)

    def compute(
        self,
        planning_inputs: dict[str, Any],
        speed: float,
        items: list[Item],
        task: dict[str, Any],
        local: Callable[[list[Item]], None],
        outputs: Callable[[list[Item]], list[str]],
    ) -> None:
        from rq import Queue, Retry
        from rq.job import JobStatus

        size = self.settings.fanout_chunk_targets
        if free_cells_upper_bound(planning_inputs) < self.settings.fanout_min_cells:
            for batch in _batches(items, size):
                local(batch)
            return
        queue = Queue(
            self.job.origin, connection=self.job.connection, serializer=self.job.serializer
        )
        helpers = min(math.ceil(len(items) / size) - 1, self._other_workers(queue))
        if helpers <= 0:  # nobody else listens: no list, no helper jobs
            batches = _batches(items, size)
            for batch in batches:
                local(batch)
            self._record(len(batches), 0, 0)
            return
        # BATCHES_PER_WORKER batches each, so that the last ones even out the load (the
        # participant that finishes first idles for at most one small batch).
        size = min(size, math.ceil(len(items) / (BATCHES_PER_WORKER * (helpers + 1))))
        batches = _batches(items, size)
        connection = self.job.connection
        todo = f"{BATCHES_PREFIX}{self.job.id}:{uuid.uuid4().hex[:8]}"
        with connection.pipeline() as pipe:
            pipe.rpush(todo, *range(len(batches)))
            pipe.expire(todo, CHUNK_TTL_S)
            pipe.execute()
        payload = {
            "planning": planning_inputs,
            "speed": speed,
            "task": task,
            "batches": batches,
            "todo": todo,
        }
        jobs = [
            queue.enqueue_call(
                "driftfleet.workers.runtime.jobs.plan_batches",
                args=(payload,),
                job_id=helper_id(self.job.id, todo, h),
                at_front=True,
                timeout=self.settings.job_timeout_s,
                ttl=CHUNK_TTL_S,
                result_ttl=600,
                failure_ttl=600,
                retry=Retry(max=self.settings.retry_max) if self.settings.retry_max else None,
                meta={"kind": "chunk", "parent": self.job.id, "helpers": helpers},
            )
            for h in range(helpers)
        ]
        mine: set[int] = set()
        try:
            for b in pop_batches(connection, todo):
                mine.add(b)
                local(batches[b])
        except BaseException:
            # The job fails (a position in an obstacle, a deadline): nobody is to plan the
            # rest, so the helpers find an empty list and those not started are dropped.
            connection.delete(todo)
            for helper in jobs:
                queue.remove(helper.id)
            raise
        # Stop waiting for others a little before our own RQ timeout would kill us.
        started = self.job.started_at.timestamp() if self.job.started_at else time.time()
        deadline = started + self.settings.job_timeout_s * DEADLINE_SHARE
        theirs = [key for b, batch in enumerate(batches) if b not in mine for key in outputs(batch)]
        pending, poll = list(jobs), POLL_INTERVAL_S
        while pending and time.time() < deadline:
            if self.store.contains_all(theirs):
                break  # every batch the others took is in: no need to wait for them to return
            statuses = self._statuses(pending)
            pending = [
                job
                for job, status in zip(pending, statuses, strict=True)
                if status in (JobStatus.STARTED, JobStatus.SCHEDULED)
                or (status == JobStatus.QUEUED and not queue.remove(job.id))
            ]
            if pending:
                time.sleep(poll)
                poll = min(MAX_POLL_INTERVAL_S, poll * 2)
        connection.delete(todo)
        remote = 0
        for b, batch in enumerate(batches):
            if b in mine:
                continue
            if self.store.contains_all(outputs(batch)):
                remote += 1
            else:
                local(batch)  # its helper failed, died or was too slow: plan it here
        self._record(len(batches), remote, len(jobs))
        finishing = {job.id for job in pending if not queue.remove(job.id)}
        for helper in jobs:
            if helper.id not in finishing:  # a finishing one expires with its result TTL
                helper.delete()

    def _record(self, chunks: int, remote: int, helpers: int) -> None:
        """Add to the job's totals: batches, batches other workers planned, helpers enqueued."""
        total = self.job.meta.get("fanout", {})
        for name, value in (("chunks", chunks), ("remote", remote), ("helpers", helpers)):
            total[name] = total.get(name, 0) + value
        self.job.meta["fanout"] = total
        self.job.save_meta()


def pop_batches(connection: Any, todo: str) -> Iterator[int]:
    """Batch indices off the list ``todo`` until it is empty."""
    while (raw := connection.lpop(todo)) is not None:
        yield int(raw)


def helper_id(parent: str, todo: str, h: int) -> str:
    """The id of helper ``h`` of the parent's batch list ``todo``."""
    return f"{parent}-chunk-{todo[-8:]}-{h}"


def parent_ended(helper_job: Any) -> str | None:
    """Why the helper's parent no longer needs it (its status, or "gone"), or None while the
    parent runs (or when the helper was enqueued on its own, with no parent)."""
    from rq.job import Job

    parent = helper_job.meta.get("parent")
    if parent is None:
        return None
    raw = helper_job.connection.hget(Job.key_for(parent), "status")
    status = raw.decode() if raw else "gone"
    return None if status == "started" else status


def drop_queued_helpers(helper_job: Any, todo: str) -> int:
    """Remove the helper's siblings nobody has started from the queue and delete them; the
    count removed. (Started ones check their parent themselves.)"""
    from rq import Queue
    from rq.exceptions import NoSuchJobError
    from rq.job import Job

    parent, count = helper_job.meta["parent"], int(helper_job.meta.get("helpers", 0))
    queue = Queue(
        helper_job.origin, connection=helper_job.connection, serializer=helper_job.serializer
    )
    dropped = 0
    for h in range(count):
        sibling = helper_id(parent, todo, h)
        if sibling != helper_job.id and queue.remove(sibling):
            dropped += 1
            with contextlib.suppress(NoSuchJobError):  # expired meanwhile
                Job.fetch(
                    sibling, connection=helper_job.connection, serializer=helper_job.serializer
                ).delete(remove_from_queue=False)
    return dropped
