"""RQ worker classes that shut down promptly and notice dead peers quickly.

RQ's workers listen for commands on a pub/sub thread that blocks up to 60 s per poll, and with
current redis-py the unsubscribe does not wake it, so every worker exit (burst end, SIGTERM)
stalls for up to a minute. Polling every second costs nothing measurable and makes a worker
stop within about a second.

A job whose worker is SIGKILLed (or whose machine dies) stays ``started`` until its heartbeat
entry in the StartedJobRegistry expires and some worker cleans the registry. RQ lets that take
``job_monitoring_interval + 60`` s plus a ``maintenance_interval`` of 10 minutes, and an idle
worker only cleans between two 405 s dequeues while a busy one never does. `PromptWorker`
bounds it (see docs/operating.md, "Faults"): heartbeat every ``worker_monitor_interval_s``, expiry
``heartbeat_grace_s`` after a missed heartbeat, registry cleaning every
``maintenance_interval_s`` whether the worker is idle (short dequeue polls) or busy (from the
heartbeat loop). It also survives a Redis outage instead of quitting, and does not retry a job
that ran out of time (it would only run out again).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import redis.exceptions
from driftfleet.workers.runtime.settings import RQ_TIMEOUT_MARKER
from rq import SimpleWorker, Worker

if TYPE_CHECKING:
    _Mixin = Worker  # the mixins below only ever sit in front of an rq worker class
else:
    _Mixin = object

PUBSUB_POLL_S = 1.0
MAX_RECONNECT_WAIT_S = 5.0
"""Longest back-off between reconnection attempts while Redis is down (rq: 60 s)."""

_REDIS_DOWN = (redis.exceptions.ConnectionError, redis.exceptions.TimeoutError, OSError)


class _PromptPubSub(_Mixin):
    def subscribe(self) -> None:  # same as rq's, with a short poll
        self.log.info("Worker %s: subscribing to channel %s", self.name, self.pubsub_channel_name)
        self.pubsub = self.connection.pubsub()
        self.pubsub.subscribe(**{self.pubsub_channel_name: self.handle_payload})
        self.pubsub_thread = self.pubsub.run_in_thread(  # type: ignore[assignment]
            sleep_time=PUBSUB_POLL_S, daemon=True, exception_handler=self._pubsub_exception_handler
        )


class _Resilient(_Mixin):
    """Shared by both worker classes: outage tolerance and no retry of timed-out jobs."""

    max_connection_wait_time = MAX_RECONNECT_WAIT_S

    def run_maintenance_tasks(self) -> None:
        # rq calls this outside its reconnecting loop: a Redis blip here would end the worker.
        try:
            super().run_maintenance_tasks()
        except _REDIS_DOWN as exc:
            self.log.warning("Worker %s: maintenance skipped (Redis: %s)", self.name, exc)

    def check_for_suspension(self, burst: bool) -> None:
        try:
            super().check_for_suspension(burst)
        except _REDIS_DOWN as exc:
            # rq's work loop calls this outside its reconnecting loop; the dequeue that follows
            # waits for Redis with back-off.
            self.log.warning("Worker %s: suspension check skipped (Redis: %s)", self.name, exc)

    def set_state(self, state: Any, pipeline: Any = None) -> None:
        if pipeline is not None:
            super().set_state(state, pipeline=pipeline)
            return
        try:
            super().set_state(state)
        except _REDIS_DOWN as exc:
            self.log.warning("Worker %s: state not saved (Redis: %s)", self.name, exc)

    def heartbeat(self, timeout: int | None = None, pipeline: Any = None) -> None:
        if pipeline is not None:
            super().heartbeat(timeout, pipeline=pipeline)
            return
        try:
            super().heartbeat(timeout)
        except _REDIS_DOWN as exc:
            self.log.warning("Worker %s: heartbeat failed, Redis unreachable: %s", self.name, exc)

    def handle_job_failure(
        self,
        job: Any,
        queue: Any,
        started_job_registry: Any = None,
        exc_string: str = "",
        execution: Any = None,
    ) -> None:
        if RQ_TIMEOUT_MARKER in (exc_string or ""):
            job.retries_left = 0  # a retry would time out the same way, only later
        super().handle_job_failure(
            job,
            queue=queue,
            started_job_registry=started_job_registry,
            exc_string=exc_string,
            execution=execution,
        )


def _defaults(kwargs: dict[str, Any]) -> float:
    """Fill rq's monitoring and maintenance intervals from the settings; return the grace."""
    from driftfleet.workers.geo import netcdf_limits
    from driftfleet.workers.runtime.settings import get_worker_settings

    settings = get_worker_settings()
    # The bounds on what a NetCDF file may declare, for every dataset a job of this worker
    # reads (its forked work-horses inherit them).
    netcdf_limits.configure(settings.dataset_limits())
    kwargs.setdefault("job_monitoring_interval", settings.worker_monitor_interval_s)
    kwargs.setdefault("maintenance_interval", settings.maintenance_interval_s)
    return float(settings.heartbeat_grace_s)


class PromptWorker(_Resilient, _PromptPubSub, Worker):
    """rq.Worker (a forked work-horse per job) that exits promptly and reaps dead peers' jobs
    within a bounded time."""

    def __init__(self, *args: Any, heartbeat_grace_s: float | None = None, **kwargs: Any) -> None:
        grace = _defaults(kwargs)
        self.heartbeat_grace_s = grace if heartbeat_grace_s is None else heartbeat_grace_s
        super().__init__(*args, **kwargs)

    @property
    def dequeue_timeout(self) -> int:
        # Block on the queue no longer than the maintenance interval, so an idle worker cleans
        # the registries on time (rq blocks worker_ttl - 15 = 405 s).
        return max(1, min(self.worker_ttl - 15, int(self.maintenance_interval)))

    def get_heartbeat_ttl(self, job: Any, working_time: float = 0.0) -> int:
        """Time until the job counts as abandoned unless heartbeated again: the next heartbeat
        is due within job_monitoring_interval; allow heartbeat_grace_s more (rq allows 60 s)."""
        interval = float(self.job_monitoring_interval)
        if job.timeout and job.timeout > 0:
            interval = min(interval, max(0.0, job.timeout - working_time))
        return int(interval + self.heartbeat_grace_s)

    def execute_job(self, job: Any, queue: Any) -> None:
        from driftfleet.workers.runtime.jobs import preload_planner

        preload_planner(job)  # a helper's planner once per worker process, not per fork
        # rq lets a Redis error while it waits on the work-horse end the worker; keep it alive:
        # the job's heartbeat then expires and it is retried once Redis is back.
        try:
            super().execute_job(job, queue)
        except _REDIS_DOWN as exc:
            self.log.warning(
                "Worker %s: lost Redis while running job %s: %s", self.name, job.id, exc
            )

    def _reap_abandoned(self) -> None:
        from rq.registry import StartedJobRegistry
        from rq.utils import now

        for queue in self.queues:
            if queue.acquire_maintenance_lock():
                try:
                    StartedJobRegistry(queue=queue).cleanup(exception_handlers=self._exc_handlers)
                finally:
                    queue.release_maintenance_lock()
        self.last_cleaned_at = now()  # type: ignore[assignment]

    def maintain_heartbeats(self, job: Any, execution: Any) -> None:
        try:
            super().maintain_heartbeats(job, execution)
            if self.should_run_maintenance_tasks:
                # Busy workers reap dead peers' jobs too (only that: the rest of rq's
                # maintenance waits for an idle moment), else those wait for an idle worker.
                self._reap_abandoned()
        except _REDIS_DOWN as exc:
            self.log.warning("Worker %s: heartbeat failed, Redis unreachable: %s", self.name, exc)


class PromptSimpleWorker(_Resilient, _PromptPubSub, SimpleWorker):
    """rq.SimpleWorker (jobs in the worker's own process) that exits promptly. It cannot
    heartbeat while a job runs, so its jobs keep rq's timeout + 60 s abandonment TTL."""
