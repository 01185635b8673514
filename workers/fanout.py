"""Fan a large cost matrix out over RQ workers by chunks of targets (sources of the reversed
Dijkstra runs), so several workers, on several machines, share one matrix.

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

from workers import cache

POLL_INTERVAL_S = 0.05


def free_cells_upper_bound(inputs: dict[str, Any]) -> int:
    r, cell = inputs["region"], inputs["grid"]["cell_size"]
    return math.ceil((r["x_max"] - r["x_min"]) / cell) * math.ceil((r["y_max"] - r["y_min"]) / cell)


class RQFanout:
    """`pipeline.Fanout` on an RQ queue; small matrices are planned locally."""

    def __init__(self, job: Any, store: cache.Store, settings: Any) -> None:
        self.job = job
        self.store = store
        self.settings = settings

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
        from rq.exceptions import InvalidJobOperation
        from rq.job import JobStatus

        queue = Queue(
            self.job.origin, connection=self.job.connection, serializer=self.job.serializer
        )
        chunks = [
            (points[i : i + size], list(keys[i : i + size])) for i in range(0, len(keys), size)
        ]
        jobs = [
            queue.enqueue_call(
                "workers.jobs.plan_fields",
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
        deadline = time.monotonic() + self.settings.job_timeout_s
        while pending:
            # Take back the next chunk nobody has started; only when none is left, wait.
            stolen = next((item for item in pending if queue.remove(item[0].id)), None)
            if stolen is not None:
                pending.remove(stolen)
                local(*stolen[1])
                continue
            for item in list(pending):
                chunk_job, (pts, ks) = item
                try:
                    status = chunk_job.get_status(refresh=True)
                except InvalidJobOperation:  # its record expired or was deleted
                    status = None
                running = status in (JobStatus.QUEUED, JobStatus.STARTED, JobStatus.SCHEDULED)
                if running and time.monotonic() < deadline:
                    continue
                pending.remove(item)
                if status == JobStatus.FINISHED and all(
                    v is not None for v in self.store.get_many(ks)
                ):
                    remote += 1
                else:
                    local(pts, ks)  # failed, lost or too slow elsewhere: plan it here
            if pending:
                time.sleep(POLL_INTERVAL_S)
        self.job.meta["fanout"] = {"chunks": len(chunks), "remote": remote}
        self.job.save_meta()
        for chunk_job in jobs:
            chunk_job.delete()
