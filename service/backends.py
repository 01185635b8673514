"""Where jobs run: RQ workers on Redis, or an embedded in-process executor.

Both expose the same small interface to the routes and run the same job function
(`workers.jobs.execute`), so the API behaves identically with and without Redis.
"""

from __future__ import annotations

import threading
import time
import uuid
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

from driftfleet.service.settings import Settings

QUEUED, RUNNING, SUCCEEDED, FAILED = "queued", "running", "succeeded", "failed"
Payload = dict[str, Any] | str
"""A JobRequest: its wire dict, or its JSON text (what the API enqueues; see service.bodies)."""
EMBEDDED_MAX_JOBS = 1000
"""Finished jobs the embedded executor remembers before forgetting the oldest."""


@dataclass
class JobView:
    """What the routes need of a job, whichever backend holds it."""

    id: str
    status: str
    progress: float
    owner: str | None
    error: dict[str, Any] | None = None
    result: dict[str, Any] | None = None


class Backend(Protocol):
    kind: str

    def submit(self, payload: Payload, owner: str | None) -> str: ...

    def get(self, job_id: str, with_result: bool = False) -> JobView | None: ...

    def redis_status(self) -> str: ...

    def close(self) -> None: ...


def outcome(returned: Any) -> tuple[str, dict[str, Any] | None, dict[str, Any] | None]:
    """(status, error, result) from a job function's return value (see workers.jobs)."""
    if isinstance(returned, dict) and returned.get("error"):
        return FAILED, returned["error"], None
    if isinstance(returned, dict) and "result" in returned:
        return SUCCEEDED, None, returned["result"]
    return FAILED, {"code": "internal_error", "message": "job returned no result", "path": []}, None


def new_job_id() -> str:
    return uuid.uuid4().hex


@dataclass
class _Record:
    owner: str | None
    submitted: float
    status: str = QUEUED
    progress: float = 0.0
    started: float | None = None
    error: dict[str, Any] | None = None
    result: dict[str, Any] | None = field(default=None, repr=False)


class EmbeddedBackend:
    """Runs jobs on threads of this process, with a shared in-memory field cache.

    A thread cannot be killed, so jobs carry a deadline (``job_timeout_s`` from their start)
    that the pipeline checks at every progress report (every few GA generations, every 0.1 s
    of HGS, every tenth of the fields): a job past it stops and ends ``failed`` with code
    ``timeout``. Should one step overrun anyway, the job is still reported failed at its
    deadline and its late result discarded.
    """

    kind = "embedded"

    def __init__(self, settings: Settings) -> None:
        from driftfleet.workers.cache import MemoryStore

        self.settings = settings
        self.store = MemoryStore()
        self.pool = ThreadPoolExecutor(
            max_workers=settings.embedded_workers, thread_name_prefix="driftfleet-job"
        )
        self.jobs: OrderedDict[str, _Record] = OrderedDict()
        self.lock = threading.Lock()

    def submit(self, payload: Payload, owner: str | None) -> str:
        job_id = new_job_id()
        with self.lock:
            self.jobs[job_id] = _Record(owner=owner, submitted=time.monotonic())
            if len(self.jobs) > EMBEDDED_MAX_JOBS:  # forget the oldest finished jobs
                done = [k for k, r in self.jobs.items() if r.status in (SUCCEEDED, FAILED)]
                for k in done[: len(self.jobs) - EMBEDDED_MAX_JOBS]:
                    del self.jobs[k]
        self.pool.submit(self._run, job_id, payload)
        return job_id

    def _run(self, job_id: str, payload: Payload) -> None:
        from driftfleet.workers.jobs import execute, throttled
        from driftfleet.workers.pipeline import Context

        with self.lock:
            record = self.jobs.get(job_id)
            if record is None:
                return
            record.status, record.started = RUNNING, time.monotonic()

        def write(fraction: float) -> None:
            record.progress = fraction

        timeout = self.settings.job_timeout_s
        ctx = Context(store=self.store, progress=throttled(write),
                      deadline=record.started + timeout, timeout_s=timeout)
        try:
            returned = execute(payload, ctx)
        except Exception as exc:  # noqa: BLE001 - a crash must end the job, not the thread
            returned = {"error": {"code": "internal_error", "message": repr(exc), "path": []}}
        with self.lock:
            if record.status != RUNNING:  # reported timed out meanwhile: keep that
                return
            record.status, record.error, record.result = outcome(returned)
            if record.status == SUCCEEDED:
                record.progress = 1.0

    def get(self, job_id: str, with_result: bool = False) -> JobView | None:
        with self.lock:
            record = self.jobs.get(job_id)
            if record is None:
                return None
            if (
                record.status == RUNNING
                and record.started is not None
                and time.monotonic() - record.started > self.settings.job_timeout_s
            ):
                record.status = FAILED
                record.error = {
                    "code": "timeout",
                    "message": f"job exceeded its timeout of {self.settings.job_timeout_s} s",
                    "path": [],
                }
            return JobView(
                id=job_id,
                status=record.status,
                progress=record.progress,
                owner=record.owner,
                error=record.error,
                result=record.result if with_result else None,
            )

    def redis_status(self) -> str:
        return "not_configured"

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class RQBackend:
    """Enqueues `workers.jobs.solve` on RQ with the JSON serializer and explicit lifetimes."""

    kind = "rq"

    def __init__(self, settings: Settings) -> None:
        from rq import Queue
        from rq.serializers import JSONSerializer

        self.settings = settings
        self.connection = redis_connection(settings)
        self.serializer = JSONSerializer
        self.queue = Queue(
            settings.queue_name, connection=self.connection, serializer=JSONSerializer
        )

    def submit(self, payload: Payload, owner: str | None) -> str:
        from rq import Retry

        s = self.settings
        job = self.queue.enqueue_call(
            "driftfleet.workers.jobs.solve",
            args=(payload,),
            job_id=new_job_id(),
            timeout=s.job_timeout_s,
            result_ttl=s.result_ttl_s,
            failure_ttl=s.failure_ttl_s,
            retry=Retry(max=s.retry_max, interval=s.retry_interval_s) if s.retry_max else None,
            meta={"owner": owner, "progress": 0.0, "kind": "solve"},
        )
        return str(job.id)

    def get(self, job_id: str, with_result: bool = False) -> JobView | None:
        from rq.exceptions import NoSuchJobError
        from rq.job import Job, JobStatus

        try:
            job = Job.fetch(job_id, connection=self.connection, serializer=self.serializer)
        except NoSuchJobError:
            return None
        if job.meta.get("kind") != "solve":
            return None
        state = job.get_status(refresh=False)
        owner = job.meta.get("owner")
        progress = float(job.meta.get("progress", 0.0))
        if state == JobStatus.FINISHED:
            status, error, result = outcome(job.return_value())
            return JobView(job_id, status, 1.0 if status == SUCCEEDED else progress, owner, error,
                           result if with_result else None)
        if state == JobStatus.STARTED and self._reap_if_abandoned(job_id):
            return self.get(job_id, with_result)
        if state == JobStatus.STARTED:
            return JobView(job_id, RUNNING, progress, owner)
        if state in (JobStatus.FAILED, JobStatus.STOPPED, JobStatus.CANCELED):
            return JobView(job_id, FAILED, progress, owner, self._failure(job, state))
        return JobView(job_id, QUEUED, progress, owner)  # queued, deferred, scheduled (retry)

    def _reap_if_abandoned(self, job_id: str) -> bool:
        """Retry (or fail) a ``started`` job whose heartbeat expired, i.e. whose worker died.

        Workers do this too, every ``maintenance_interval_s``; doing it here as well keeps the
        bound when no worker is left alive, and costs one ZRANGEBYSCORE per poll of a running
        job. The queue's maintenance lock keeps two cleaners from retrying a job twice.
        """
        from rq.registry import StartedJobRegistry

        registry = StartedJobRegistry(queue=self.queue)
        if job_id not in registry.get_expired_job_ids():
            return False
        if not self.queue.acquire_maintenance_lock():
            return False  # a worker is cleaning right now
        try:
            registry.cleanup()
        finally:
            self.queue.release_maintenance_lock()
        return True

    @staticmethod
    def _failure(job: Any, state: Any) -> dict[str, Any]:
        """The contract's error object for an RQ failure, from the text RQ recorded.

        RQ stores a traceback ending in ``JobTimeoutException: Task exceeded maximum timeout
        value (N seconds)`` on timeout, ``Moved to FailedJobRegistry, due to AbandonedJobError,
        at ...`` when a dead worker's job is cleaned up with no retry left, and ``Work-horse
        terminated unexpectedly; waitpid returned ...`` when the forked work-horse died.
        """
        from rq.job import JobStatus

        latest = job.latest_result()
        text = (getattr(latest, "exc_string", None) or "").strip()
        last = text.splitlines()[-1] if text else ""
        if state in (JobStatus.STOPPED, JobStatus.CANCELED):
            code, message = "canceled", f"job was {state.value}"
        elif "JobTimeoutException" in text:
            code, message = "timeout", f"job exceeded its timeout of {job.timeout} s"
        elif "AbandonedJobError" in text:
            code, message = "worker_died", "the worker running this job died and no retry is left"
        elif "Work-horse terminated" in text:
            code, message = "worker_died", f"the job's work-horse process died: {last[:300]}"
        else:
            code, message = "internal_error", (last or f"job {state.value}")[:500]
        return {"code": code, "message": message, "path": []}

    def redis_status(self) -> str:
        from redis.exceptions import RedisError

        try:
            self.connection.ping()
            return "ok"
        except (RedisError, OSError):
            return "unreachable"

    def close(self) -> None:
        self.connection.close()


def redis_connection(settings: Settings) -> Any:
    """The API's queue connection: a short connect timeout (a Redis that is down refuses, or
    misses it, so the API answers 503 within about a second), a read timeout longer than a
    healthy Redis's stalls (a slow fsync delays a reply, it is not an outage), and one
    immediate retry on a broken connection only (a stale pooled socket after a Redis restart).
    Never a retry after a read timeout: the command may have run, and an enqueue run twice
    would run the job twice."""
    from redis import Redis
    from redis.backoff import NoBackoff
    from redis.exceptions import ConnectionError as RedisConnectionError
    from redis.retry import Retry

    assert settings.redis_url is not None
    return Redis.from_url(
        settings.redis_url,
        socket_connect_timeout=settings.redis_timeout_s,
        socket_timeout=settings.redis_read_timeout_s,
        retry=Retry(NoBackoff(), 1, supported_errors=(RedisConnectionError,)),
        health_check_interval=10,
    )


def make_backend(settings: Settings) -> Backend:
    return RQBackend(settings) if settings.redis_url else EmbeddedBackend(settings)
