"""Fan a large cost matrix out over RQ workers by chunks of targets (sources of the reversed
Dijkstra runs), so several workers, on several machines, share one matrix.

The parent job enqueues one chunk job per group of targets (at the front of the queue), plans
the first group itself and then *steals back* every chunk that no worker has started yet
(an atomic LREM on the queue), waiting only for chunks another worker is running. So one worker
alone never deadlocks waiting for itself, two workers split the work, and since every field is
planned independently from the same graph the result is identical however the chunks land.

A chunk is only worth running while its parent runs. A parent that fails (an exception, its
timeout) removes its queued chunks on the way out; one that cannot (its worker was SIGKILLed)
leaves them at the front of the queue, so a chunk first checks its parent (`parent_ended`)
and, if the parent is no longer running (failed, canceled, timed out, gone, or queued again
for a retry that will enqueue chunks of its own), plans nothing, removes its queued siblings
(`drop_queued_chunks`) and itself: the jobs behind them wait for one quick skip, not for
every orphan's planning.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from driftfleet.workers import cache

POLL_INTERVAL_S = 0.05
MAX_POLL_INTERVAL_S = 1.0
DEADLINE_SHARE = 0.9
"""Part of the job timeout after which the parent plans unfinished chunks itself."""
CHUNK_TTL_S = 3600
"""Chunk jobs nobody ran expire instead of lingering in a noeviction Redis."""


def free_cells_upper_bound(inputs: dict[str, Any]) -> int:
    from driftfleet.schemas.scenario import Region, metric_bounds

    # A geographic region is in degrees: count cells over its projected box in metres.
    x0, y0, x1, y1 = metric_bounds(inputs.get("crs", "local"), Region(**inputs["region"]))
    cell = inputs["grid"]["cell_size"]
    return math.ceil((x1 - x0) / cell) * math.ceil((y1 - y0) / cell)


class RQFanout:
    """`pipeline.Fanout` on an RQ queue; small matrices are planned locally."""

    def __init__(self, job: Any, store: cache.Store, settings: Any) -> None:
        self.job = job
        self.store = store
        self.settings = settings

    def _statuses(self, jobs: Sequence[Any]) -> list[Any]:
        """Every chunk's status in one round trip (None for a vanished record)."""
        from rq.job import JobStatus

        with self.job.connection.pipeline() as pipe:
            for job in jobs:
                pipe.hget(job.key, "status")
            raw = pipe.execute()
        return [JobStatus(v.decode()) if v else None for v in raw]

    def compute(
        self,
        planning_inputs: dict[str, Any],
        speed: float,
        points: np.ndarray,
        keys: Sequence[str],
        local: Callable[[np.ndarray, Sequence[str]], None],
    ) -> None:
        size = self.settings.fanout_chunk_targets
        if free_cells_upper_bound(planning_inputs) < self.settings.fanout_min_cells or (
            len(keys) <= size
        ):
            local(points, keys)
            return
        from rq import Queue, Retry

        queue = Queue(
            self.job.origin, connection=self.job.connection, serializer=self.job.serializer
        )
        chunks = [
            (points[i : i + size], list(keys[i : i + size])) for i in range(0, len(keys), size)
        ]
        jobs = [
            queue.enqueue_call(
                "driftfleet.workers.jobs.plan_fields",
                args=(
                    {
                        "planning": planning_inputs,
                        "speed": speed,
                        "points": pts.tolist(),
                        "keys": ks,
                    },
                ),
                job_id=f"{self.job.id}-chunk-{c}",
                at_front=True,
                timeout=self.settings.job_timeout_s,
                ttl=CHUNK_TTL_S,
                result_ttl=600,
                failure_ttl=600,
                retry=Retry(max=self.settings.retry_max) if self.settings.retry_max else None,
                meta={"kind": "chunk", "parent": self.job.id, "chunks": len(chunks)},
            )
            for c, (pts, ks) in enumerate(chunks[1:], start=1)
        ]
        try:
            self._gather(queue, jobs, chunks, local)
        finally:
            # On the way out with an error (e.g. our timeout), no chunk of ours may run on.
            for chunk_job in jobs:
                if queue.remove(chunk_job.id):
                    chunk_job.delete()

    def _gather(
        self,
        queue: Any,
        jobs: list[Any],
        chunks: list[tuple[np.ndarray, list[str]]],
        local: Callable[[np.ndarray, Sequence[str]], None],
    ) -> None:
        """Plan the first chunk, steal back or wait for the others (see the module doc)."""
        from rq.job import JobStatus

        local(*chunks[0])
        pending = list(zip(jobs, chunks[1:], strict=True))
        remote = 0
        # Stop waiting for others a little before our own RQ timeout would kill us.
        started = self.job.started_at.timestamp() if self.job.started_at else time.time()
        deadline = started + self.settings.job_timeout_s * DEADLINE_SHARE
        poll = POLL_INTERVAL_S
        while pending:
            statuses = self._statuses([item[0] for item in pending])
            # Take back a chunk nobody has started (an atomic LREM), then look again.
            stolen = next(
                (item for item, status in zip(pending, statuses, strict=True)
                 if status == JobStatus.QUEUED and queue.remove(item[0].id)),
                None,
            )
            if stolen is not None:
                pending.remove(stolen)
                local(*stolen[1])
                poll = POLL_INTERVAL_S
                continue
            late = time.time() > deadline
            for item, status in zip(list(pending), statuses, strict=True):
                if status in (JobStatus.QUEUED, JobStatus.STARTED, JobStatus.SCHEDULED) and (
                    not late
                ):
                    continue
                pending.remove(item)
                _, (pts, ks) = item
                if status == JobStatus.FINISHED and self.store.contains_all(ks):
                    remote += 1
                else:
                    local(pts, ks)  # failed, lost or too slow elsewhere: plan it here
            if pending:
                time.sleep(poll)
                poll = min(MAX_POLL_INTERVAL_S, poll * 2)
        self.job.meta["fanout"] = {"chunks": len(chunks), "remote": remote}
        self.job.save_meta()
        for chunk_job in jobs:
            chunk_job.delete()


def parent_ended(chunk_job: Any) -> str | None:
    """Why the chunk's parent no longer needs it (its status, or "gone"), or None while the
    parent runs."""
    from rq.job import Job

    parent = chunk_job.meta.get("parent")
    if parent is None:  # enqueued on its own (no fan-out parent to wait for)
        return None
    raw = chunk_job.connection.hget(Job.key_for(parent), "status")
    status = raw.decode() if raw else "gone"
    return None if status == "started" else status


def drop_queued_chunks(chunk_job: Any) -> int:
    """Remove the chunk's siblings nobody has started from the queue and delete them; the
    count removed. (Started ones check their parent themselves.)"""
    from rq import Queue
    from rq.exceptions import NoSuchJobError
    from rq.job import Job

    parent, count = chunk_job.meta["parent"], int(chunk_job.meta.get("chunks", 0))
    queue = Queue(chunk_job.origin, connection=chunk_job.connection,
                  serializer=chunk_job.serializer)
    dropped = 0
    for c in range(1, count):
        sibling = f"{parent}-chunk-{c}"
        if sibling != chunk_job.id and queue.remove(sibling):
            dropped += 1
            with contextlib.suppress(NoSuchJobError):  # expired meanwhile
                Job.fetch(sibling, connection=chunk_job.connection,
                          serializer=chunk_job.serializer).delete(remove_from_queue=False)
    return dropped
