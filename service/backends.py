"""Where jobs run: RQ workers on Redis, or an embedded in-process executor.

Both expose the same small interface to the routes and run the same job function
(`workers.runtime.jobs.execute`), so the API behaves identically with and without Redis.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import threading
import time
import uuid
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Protocol

from driftfleet.schemas.jobs import FINISHED_STATES, JobState
from driftfleet.service.settings import Settings
from driftfleet.workers.errors import timeout_message
from driftfleet.workers.geo.datasets import DatasetStore, MemoryDatasets, RedisDatasets
from driftfleet.workers.runtime.cancels import cancel_key, is_canceled
from driftfleet.workers.runtime.settings import RQ_TIMEOUT_MARKER

# The job states are the contract's (JobState, a str enum): one definition for the API, the
# backends and the SDK.
QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELED = (
    JobState.queued,
    JobState.running,
    JobState.succeeded,
    JobState.failed,
    JobState.canceled,
)
FINISHED = FINISHED_STATES
Payload = dict[str, Any] | str
"""A JobRequest: its wire dict, or its JSON text (what the API enqueues; see service.bodies)."""
EMBEDDED_MAX_JOBS = 1000
"""Finished jobs the embedded executor remembers before forgetting the oldest."""
CANCEL_WAIT_S = 2.0
"""How long a DELETE waits for a worker to confirm that it stopped a running job."""

logger = logging.getLogger(__name__)


@dataclass
class JobView:
    """What the routes need of a job, whichever backend holds it."""

    id: str
    status: str
    progress: float
    owner: str | None
    error: dict[str, Any] | None = None
    result: dict[str, Any] | None = None
    created: float | None = None
    request: dict[str, Any] | None = None
    """The job's request (scenario, algorithm...), when asked for with ``with_request``."""
    """Submission time, seconds since the epoch."""


class IdempotencyConflictError(Exception):
    """An Idempotency-Key already names a job submitted with another body."""

    def __init__(self, job_id: str) -> None:
        super().__init__(job_id)
        self.job_id = job_id


class Backend(Protocol):
    kind: str
    datasets: DatasetStore

    def submit(
        self, payload: Payload, owner: str | None, idempotency_key: str | None = None
    ) -> tuple[str, bool]:
        """Queue a job; (its id, True) or, for a key seen before with the same payload, (the
        first job's id, False). Raises IdempotencyConflictError for another payload."""
        ...

    def owns(self, job_id: str, owner: str | None) -> bool:
        """Whether ``job_id`` is one of ``owner``'s jobs, without reading the job itself (so
        the time taken does not tell another key's job from a missing one)."""
        ...

    def get(
        self, job_id: str, with_result: bool = False, with_request: bool = False
    ) -> JobView | None: ...

    def list_jobs(
        self, owner: str | None, limit: int, cursor: str | None
    ) -> tuple[list[JobView], str | None]:
        """The owner's jobs newest first, after ``cursor``; and the cursor of the next page."""
        ...

    def cancel(self, job_id: str) -> JobView | None:
        """Cancel a queued or running job; the job as it is afterwards."""
        ...

    def redis_status(self) -> str: ...

    def close(self) -> None: ...


def fingerprint(payload: Payload) -> str:
    """What "the same body" means for Idempotency-Key: the validated request, canonically
    (the API hands over its canonical JSON text: the model's field order, so only the order of
    ``options`` keys as sent can tell two equal requests apart)."""
    text = payload if isinstance(payload, str) else json.dumps(payload, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def as_text(payload: Payload) -> str:
    """A payload as compact JSON text (the API's already is)."""
    return payload if isinstance(payload, str) else json.dumps(payload, separators=(",", ":"))


def as_dict(payload: Any) -> dict[str, Any] | None:
    """A stored payload (JSON text or a dict) as a dict."""
    if payload is None:
        return None
    return json.loads(payload) if isinstance(payload, str) else dict(payload)


def idempotency_slot(owner: str | None, key: str) -> str:
    """Keys are per API key: two callers using the same Idempotency-Key never meet."""
    return hashlib.sha256(f"{owner or '-'}\n{key}".encode()).hexdigest()


def parse_cursor(cursor: str) -> tuple[int, str]:
    """A page cursor, ``<submission time in microseconds>-<id>`` of the page's last job, as
    (micros, id): the next page holds the jobs that sort after it."""
    micros, _, job_id = cursor.partition("-")
    return int(micros), job_id


def canceled_error(job_id: str) -> dict[str, Any]:
    return {"code": "canceled", "message": f"job {job_id!r} was canceled", "path": []}


def outcome(returned: Any) -> tuple[str, dict[str, Any] | None, dict[str, Any] | None]:
    """(status, error, result) from a job function's return value (see workers.runtime.jobs)."""
    if isinstance(returned, dict) and returned.get("error"):
        return FAILED, returned["error"], None
    if isinstance(returned, dict) and "result" in returned:
        return SUCCEEDED, None, returned["result"]
    return FAILED, {"code": "internal_error", "message": "job returned no result", "path": []}, None


def new_job_id() -> str:
    return uuid.uuid4().hex


class JobCanceledError(Exception):
    """Raised inside an embedded job's progress report once the job is canceled."""


@dataclass
class _Record:
    owner: str | None
    created: float
    status: str = QUEUED
    progress: float = 0.0
    started: float | None = None
    error: dict[str, Any] | None = None
    result: dict[str, Any] | None = field(default=None, repr=False)
    idempotency: tuple[str, str] | None = None
    # Kept as compact JSON (bounded by the body limit) rather than as the far larger tree of
    # Python objects, for the job's map.
    request: str | None = field(default=None, repr=False)
    """(slot, payload fingerprint) when submitted with an Idempotency-Key."""


class EmbeddedBackend:
    """Runs jobs on threads of this process, with a shared in-memory field cache.

    A thread cannot be killed, so jobs carry a deadline (``job_timeout_s`` from their start)
    that the pipeline checks at every progress report (every few GA generations, every 0.1 s
    of HGS, every tenth of the fields): a job past it stops and ends ``failed`` with code
    ``timeout``. Should one step overrun anyway, the job is still reported failed at its
    deadline and its late result discarded. Canceling works the same way: a canceled job is
    reported ``canceled`` at once and stops at its next progress report.
    """

    kind = "embedded"

    def __init__(self, settings: Settings) -> None:
        from driftfleet.workers.pipeline.cache import MemoryStore

        self.settings = settings
        self.store = MemoryStore()
        self.datasets: DatasetStore = MemoryDatasets()
        self.pool = ThreadPoolExecutor(
            max_workers=settings.embedded_workers, thread_name_prefix="driftfleet-job"
        )
        self.jobs: OrderedDict[str, _Record] = OrderedDict()
        self.idempotent: dict[str, str] = {}
        """Idempotency slot -> job id."""
        self.lock = threading.Lock()
        self.request_bytes = 0
        """Length of every kept job's request text."""
        self.max_request_bytes = settings.embedded_max_request_bytes
        """Past it the oldest finished jobs are forgotten (1000 finished jobs of 4 MiB
        requests would otherwise hold 4 GiB)."""

    def submit(
        self, payload: Payload, owner: str | None, idempotency_key: str | None = None
    ) -> tuple[str, bool]:
        job_id = new_job_id()
        with self.lock:
            idempotency = None
            if idempotency_key is not None:
                idempotency = (idempotency_slot(owner, idempotency_key), fingerprint(payload))
                first = self.jobs.get(self.idempotent.get(idempotency[0], ""))
                if first is not None and first.idempotency is not None:
                    if first.idempotency[1] != idempotency[1]:
                        raise IdempotencyConflictError(self.idempotent[idempotency[0]])
                    return self.idempotent[idempotency[0]], False
                self.idempotent[idempotency[0]] = job_id
            text = as_text(payload)
            self.jobs[job_id] = _Record(
                owner=owner,
                request=text,
                created=time.time(),
                idempotency=idempotency,
            )
            self.request_bytes += len(text)
            self._forget_oldest()
        self.pool.submit(self._run, job_id, payload)
        return job_id, True

    def _forget_oldest(self) -> None:
        """Forget the oldest finished jobs while more than EMBEDDED_MAX_JOBS are kept or
        their requests' text passes the byte budget (jobs not finished are never forgotten)."""
        if len(self.jobs) <= EMBEDDED_MAX_JOBS and self.request_bytes <= self.max_request_bytes:
            return
        for k in [k for k, r in self.jobs.items() if r.status in FINISHED]:
            if len(self.jobs) <= EMBEDDED_MAX_JOBS and self.request_bytes <= self.max_request_bytes:
                break
            forgotten = self.jobs.pop(k)
            self.request_bytes -= len(forgotten.request or "")
            if forgotten.idempotency is not None:
                self.idempotent.pop(forgotten.idempotency[0], None)

    def owns(self, job_id: str, owner: str | None) -> bool:
        with self.lock:
            record = self.jobs.get(job_id)
            return record is not None and record.owner == owner

    def _run(self, job_id: str, payload: Payload) -> None:
        from driftfleet.workers.pipeline import Context
        from driftfleet.workers.planning.parallel import machine_threads, using_threads
        from driftfleet.workers.runtime.jobs import execute, throttled

        with self.lock:
            record = self.jobs.get(job_id)
            if record is None or record.status != QUEUED:  # forgotten or canceled
                return
            record.status, record.started = RUNNING, time.monotonic()

        def write(fraction: float) -> None:
            if record.status == CANCELED:
                raise JobCanceledError(job_id)
            record.progress = fraction

        timeout = self.settings.job_timeout_s
        ctx = Context(
            store=self.store,
            datasets=self.datasets,
            progress=throttled(write),
            deadline=record.started + timeout,
            timeout_s=timeout,
        )
        try:
            with using_threads(self.settings.threads_or(machine_threads())):
                returned = execute(payload, ctx)
        except Exception as exc:
            logger.exception("embedded job %s crashed", job_id)
            returned = {"error": {"code": "internal_error", "message": repr(exc), "path": []}}
        with self.lock:
            if record.status != RUNNING:  # timed out or canceled meanwhile: keep that
                return
            record.status, record.error, record.result = outcome(returned)
            if record.status == SUCCEEDED:
                record.progress = 1.0

    def get(
        self, job_id: str, with_result: bool = False, with_request: bool = False
    ) -> JobView | None:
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
                    "message": timeout_message(self.settings.job_timeout_s),
                    "path": [],
                }
            return self._view(job_id, record, with_result, with_request)

    @staticmethod
    def _view(
        job_id: str, record: _Record, with_result: bool = False, with_request: bool = False
    ) -> JobView:
        return JobView(
            id=job_id,
            status=record.status,
            progress=record.progress,
            owner=record.owner,
            error=record.error,
            result=record.result if with_result else None,
            created=record.created,
            request=json.loads(record.request) if with_request and record.request else None,
        )

    def list_jobs(
        self, owner: str | None, limit: int, cursor: str | None
    ) -> tuple[list[JobView], str | None]:
        with self.lock:
            mine = [
                (round(r.created * 1e6), job_id)
                for job_id, r in self.jobs.items()
                if r.owner == owner
            ]
        mine.sort(reverse=True)
        if cursor is not None:
            after = parse_cursor(cursor)
            mine = [entry for entry in mine if entry < after]
        views = [view for _, job_id in mine[:limit] if (view := self.get(job_id)) is not None]
        if len(mine) <= limit or not views:
            return views, None
        return views, f"{mine[limit - 1][0]}-{mine[limit - 1][1]}"

    def cancel(self, job_id: str) -> JobView | None:
        with self.lock:
            record = self.jobs.get(job_id)
            if record is None:
                return None
            if record.status in (QUEUED, RUNNING):
                # A queued job never starts; a running one stops at its next progress report.
                record.status, record.error = CANCELED, canceled_error(job_id)
            return self._view(job_id, record)

    def redis_status(self) -> str:
        return "not_configured"

    def close(self) -> None:
        self.pool.shutdown(wait=False, cancel_futures=True)


class RQBackend:
    """Enqueues `workers.runtime.jobs.solve` on RQ with the JSON serializer and explicit
    lifetimes."""

    kind = "rq"

    def __init__(self, settings: Settings) -> None:
        from rq import Queue
        from rq.serializers import JSONSerializer

        self.settings = settings
        self.connection = redis_connection(settings)
        self.datasets: DatasetStore = RedisDatasets(self.connection, settings.dataset_ttl_s)
        self.serializer = JSONSerializer
        self.queue = Queue(
            settings.queue_name, connection=self.connection, serializer=JSONSerializer
        )

    def _key(self, *parts: str) -> str:
        return ":".join(("driftfleet", self.settings.queue_name, *parts))

    def _index(self, owner: str | None) -> str:
        """The owner's jobs: a sorted set of ids scored by submission time (microseconds)."""
        return self._key("jobs", owner or "-")

    def submit(
        self, payload: Payload, owner: str | None, idempotency_key: str | None = None
    ) -> tuple[str, bool]:
        from redis.exceptions import WatchError

        slot = (
            None
            if idempotency_key is None
            else self._key("idempotency", idempotency_slot(owner, idempotency_key))
        )
        body = fingerprint(payload)
        while True:
            with self.connection.pipeline() as pipe:
                try:
                    if slot is not None:
                        # WATCH makes "the key is free" and "enqueue under it" one step: two
                        # concurrent requests with one key cannot both enqueue.
                        pipe.watch(slot)
                        first = self._idempotent_job(pipe.get(slot), body)
                        if first is not None:
                            return first, False
                        pipe.multi()
                    job_id = self._enqueue(payload, owner, pipe, slot, body)
                    pipe.execute()
                    return job_id, True
                except WatchError:
                    continue

    def _idempotent_job(self, stored: bytes | str | None, body: str) -> str | None:
        """The job a stored Idempotency-Key record names, if it still exists."""
        from rq.job import Job

        if stored is None:
            return None
        record = json.loads(stored)
        if not Job.exists(record["job"], connection=self.connection):
            return None  # expired (or never enqueued): the key is free again
        if record["body"] != body:
            raise IdempotencyConflictError(record["job"])
        return str(record["job"])

    def _enqueue(
        self, payload: Payload, owner: str | None, pipe: Any, slot: str | None, body: str
    ) -> str:
        from rq import Retry

        s = self.settings
        job_id, now = new_job_id(), time.time()
        keep = max(s.result_ttl_s, s.failure_ttl_s)
        self.queue.enqueue_call(
            "driftfleet.workers.runtime.jobs.solve",
            args=(payload,),
            job_id=job_id,
            timeout=s.job_timeout_s,
            result_ttl=s.result_ttl_s,
            failure_ttl=s.failure_ttl_s,
            retry=Retry(max=s.retry_max, interval=s.retry_interval_s) if s.retry_max else None,
            meta={"owner": owner, "progress": 0.0, "kind": "solve", "created": now},
            pipeline=pipe,
        )
        if not pipe.explicit_transaction:
            pipe.multi()
        if slot is not None:
            pipe.set(slot, json.dumps({"job": job_id, "body": body}), ex=keep)
        index = self._index(owner)
        micros = round(now * 1e6)
        pipe.zadd(index, {job_id: micros})
        # Jobs older than their longest lifetime are gone from Redis: drop them from the index.
        pipe.zremrangebyscore(index, "-inf", micros - keep * 10**6)
        pipe.expire(index, keep)
        return job_id

    def owns(self, job_id: str, owner: str | None) -> bool:
        # One ZSCORE on the owner's index, the same small reply for a missing id and another
        # key's job: the job (whose body may be megabytes) is never read to find out.
        return self.connection.zscore(self._index(owner), job_id) is not None

    def get(
        self, job_id: str, with_result: bool = False, with_request: bool = False
    ) -> JobView | None:
        from rq.exceptions import NoSuchJobError
        from rq.job import Job, JobStatus

        try:
            job = Job.fetch(job_id, connection=self.connection, serializer=self.serializer)
        except NoSuchJobError:
            return None
        if job.meta.get("kind") != "solve":
            return None
        canceled = is_canceled(self.connection, self.settings.queue_name, job_id)
        if (
            not canceled
            and job.get_status(refresh=False) == JobStatus.STARTED
            and self._reap_if_abandoned(job_id)
        ):
            return self.get(job_id, with_result, with_request)
        return self._view(job, with_result, with_request, canceled)

    def _view(
        self,
        job: Any,
        with_result: bool = False,
        with_request: bool = False,
        canceled: bool = False,
    ) -> JobView:
        from rq.job import JobStatus

        state = job.get_status(refresh=False)
        owner = job.meta.get("owner")
        progress = float(job.meta.get("progress", 0.0))
        created = job.meta.get("created")
        view = JobView(
            job.id,
            QUEUED,
            progress,
            owner,
            created=created,
            request=as_dict(job.args[0]) if with_request and job.args else None,
        )
        if canceled:  # answered canceled once: canceled for good, whatever RQ recorded
            view.status, view.error = CANCELED, canceled_error(job.id)
        elif state == JobStatus.FINISHED:
            view.status, view.error, result = outcome(job.return_value())
            view.progress = 1.0 if view.status == SUCCEEDED else progress
            view.result = result if with_result else None
        elif state == JobStatus.STARTED:
            view.status = RUNNING
        elif state in (JobStatus.STOPPED, JobStatus.CANCELED):
            view.status, view.error = CANCELED, canceled_error(job.id)
        elif state == JobStatus.FAILED:
            view.status, view.error = FAILED, self._failure(job)
        return view  # otherwise queued, deferred or scheduled (a retry): queued

    def list_jobs(
        self, owner: str | None, limit: int, cursor: str | None
    ) -> tuple[list[JobView], str | None]:
        from rq.job import Job

        index = self._index(owner)
        after = parse_cursor(cursor) if cursor else None
        page: list[tuple[JobView, int]] = []
        while len(page) <= limit:  # one more than asked tells whether a next page exists
            entries = self._older(index, after, limit + 1 - len(page))
            if not entries:
                break
            ids = [job_id for job_id, _ in entries]
            jobs = Job.fetch_many(ids, connection=self.connection, serializer=self.serializer)
            gone = [job_id for job_id, job in zip(ids, jobs, strict=True) if job is None]
            if gone:  # expired since: forget them
                self.connection.zrem(index, *gone)
            flags = self.connection.mget(
                [cancel_key(self.settings.queue_name, job_id) for job_id in ids]
            )
            page += [
                (self._view(job, canceled=flag is not None), micros)
                for job, flag, (_, micros) in zip(jobs, flags, entries, strict=True)
                if job is not None
            ]
            after = (entries[-1][1], entries[-1][0])
        if len(page) <= limit:
            return [view for view, _ in page], None
        view, micros = page[limit - 1]
        return [view for view, _ in page[:limit]], f"{micros}-{view.id}"

    def _older(
        self, index: str, after: tuple[int, str] | None, count: int
    ) -> list[tuple[str, int]]:
        """Up to ``count`` (id, micros) after ``after`` in newest-first order; ties in time go
        by id, descending, as ZREVRANGEBYSCORE orders them."""

        def decoded(raw: Any) -> list[tuple[str, int]]:
            return [(member.decode(), int(score)) for member, score in raw]

        if after is None:
            return decoded(
                self.connection.zrevrangebyscore(
                    index, "+inf", "-inf", start=0, num=count, withscores=True
                )
            )
        micros, last = after
        ties = decoded(self.connection.zrevrangebyscore(index, micros, micros, withscores=True))
        entries = [entry for entry in ties if entry[0] < last][:count]
        if len(entries) < count:
            entries += decoded(
                self.connection.zrevrangebyscore(
                    index, f"({micros}", "-inf", start=0, num=count - len(entries), withscores=True
                )
            )
        return entries

    def cancel(self, job_id: str) -> JobView | None:
        from rq.command import send_stop_job_command
        from rq.exceptions import InvalidJobOperation, NoSuchJobError
        from rq.job import Job, JobStatus

        try:
            job = Job.fetch(job_id, connection=self.connection, serializer=self.serializer)
        except NoSuchJobError:
            return None
        # The flag first: from here on the job reads canceled, and a worker that already took
        # it off the queue does not start it, or stops at its next progress report.
        keep = max(self.settings.result_ttl_s, self.settings.failure_ttl_s)
        self.connection.set(cancel_key(self.settings.queue_name, job_id), 1, ex=keep)
        if job.get_status(refresh=False) not in (
            JobStatus.STARTED,
            JobStatus.FINISHED,
            JobStatus.FAILED,
            JobStatus.STOPPED,
            JobStatus.CANCELED,
        ):
            with contextlib.suppress(InvalidJobOperation):
                job.cancel()  # off the queue (or the retry schedule): it never starts
        # A worker may have taken the job meanwhile (or had it already): ask it to kill the
        # work-horse, and give it a moment to say so.
        deadline = time.monotonic() + CANCEL_WAIT_S
        asked = 0.0
        while True:
            state = job.get_status(refresh=True)
            if state != JobStatus.STARTED or time.monotonic() > deadline:
                break
            if time.monotonic() - asked > 0.5:
                send_stop_job_command(self.connection, job_id, serializer=self.serializer)
                asked = time.monotonic()
            time.sleep(0.02)
        job.refresh()  # type: ignore[no-untyped-call]  # rq leaves it untyped
        return self._view(job, canceled=True)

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
            self.queue.release_maintenance_lock()  # type: ignore[no-untyped-call]  # rq leaves it untyped
        return True

    @staticmethod
    def _failure(job: Any) -> dict[str, Any]:
        """The contract's error object for an RQ failure, from the text RQ recorded.

        RQ stores a traceback ending in ``JobTimeoutException: Task exceeded maximum timeout
        value (N seconds)`` on timeout, ``Moved to FailedJobRegistry, due to AbandonedJobError,
        at ...`` when a dead worker's job is cleaned up with no retry left, and ``Work-horse
        terminated unexpectedly; waitpid returned ...`` when the forked work-horse died.
        """
        latest = job.latest_result()
        text = (getattr(latest, "exc_string", None) or "").strip()
        last = text.splitlines()[-1] if text else ""
        if RQ_TIMEOUT_MARKER in text:
            code, message = "timeout", timeout_message(job.timeout)
        elif "AbandonedJobError" in text:
            code, message = "worker_died", "the worker running this job died and no retry is left"
        elif "Work-horse terminated" in text:
            code, message = "worker_died", f"the job's work-horse process died: {last[:300]}"
        else:
            code, message = "internal_error", (last or "job failed")[:500]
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
