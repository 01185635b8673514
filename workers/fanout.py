"""Fan a large cost matrix out over RQ workers by chunks of targets (sources of the reversed
Dijkstra runs), so several workers, on several machines, share one matrix. A chunk job leaves
its targets' matrix columns in the cache (and their fields, for jobs small enough to keep
them), which the parent reads back.

The parent job enqueues one chunk job per group of targets (at the front of the queue), plans
the first group itself and then *steals back* every chunk that no worker has started yet
(an atomic LREM on the queue), waiting only for chunks another worker is running. So one worker
alone never deadlocks waiting for itself, two workers split the work, and since every field is
planned independently from the same graph the result is identical however the chunks land.
"""

from __future__ import annotations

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
    r, cell = inputs["region"], inputs["grid"]["cell_size"]
    return math.ceil((r["x_max"] - r["x_min"]) / cell) * math.ceil((r["y_max"] - r["y_min"]) / cell)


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
        sources: np.ndarray,
        keep_fields: bool,
        local: Callable[[np.ndarray, Sequence[str]], None],
    ) -> None:
        size = self.settings.fanout_chunk_targets
        if free_cells_upper_bound(planning_inputs) < self.settings.fanout_min_cells or (
            len(keys) <= size
        ):
            local(points, keys)
            return
        from rq import Queue, Retry
        from rq.job import JobStatus

        queue = Queue(
            self.job.origin, connection=self.job.connection, serializer=self.job.serializer
        )
        chunks = [
            (points[i : i + size], list(keys[i : i + size])) for i in range(0, len(keys), size)
        ]
        source_list = sources.tolist()
        digest = cache.sources_digest(sources)
        jobs = [
            queue.enqueue_call(
                "driftfleet.workers.jobs.plan_fields",
                args=(
                    {
                        "planning": planning_inputs,
                        "speed": speed,
                        "points": pts.tolist(),
                        "keys": ks,
                        "sources": source_list,
                        "keep_fields": keep_fields,
                    },
                ),
                job_id=f"{self.job.id}-chunk-{c}",
                at_front=True,
                timeout=self.settings.job_timeout_s,
                ttl=CHUNK_TTL_S,
                result_ttl=600,
                failure_ttl=600,
                retry=Retry(max=self.settings.retry_max) if self.settings.retry_max else None,
                meta={"kind": "chunk", "parent": self.job.id},
            )
            for c, (pts, ks) in enumerate(chunks[1:], start=1)
        ]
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
                if status == JobStatus.FINISHED and self.store.contains_all(
                    [cache.column_key(k, digest) for k in ks]
                ):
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
