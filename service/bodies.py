"""Job request bodies parsed and validated off the event loop, a bounded number at a time.

A large scenario (a few MB of polygon vertices) takes about a second to parse and validate,
and the steps that take longest (``json.loads``, pydantic's dump, ``json.dumps`` when the job
is enqueued) hold the GIL for the whole call, so a thread would still stall the event loop
(and with it ``/v1/health``). Bodies over `INLINE_MAX_BYTES` are therefore handled in worker
*processes* (``DRIFTFLEET_VALIDATION_PROCESSES``), which hand back the canonical JSON text of
the validated request; that text is the job's payload as is, so nothing large is parsed or
serialised in the API's process. At most ``DRIFTFLEET_VALIDATION_QUEUE`` large bodies wait
for a process; one more is answered 503 with Retry-After, so memory for waiting bodies is
bounded too. Small bodies (most requests) are validated on a thread: their GIL holds are a
few milliseconds and a process round trip would only add latency.

The outcome is the same as FastAPI's own body handling: 400 for bytes that are not text,
422 ``json_invalid`` at ``["body", offset]`` for malformed JSON, 422 with each culprit's
``loc`` for an invalid request; and 422 ``json_too_deep`` for JSON nested deeper than Python's
recursion limit lets it parse (about 1000 levels; a scenario needs fewer than 10), whether
validated inline or in a validation process.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Annotated, Any

import anyio.to_thread
from driftfleet.schemas.examples import JOB_REQUEST_EXAMPLE
from driftfleet.service.errors import ServiceError
from driftfleet.service.settings import Settings
from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError

INLINE_MAX_BYTES = 256 * 1024
"""Bodies up to this size are validated on a thread (their GIL holds are milliseconds)."""

JOB_REQUEST_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {"$ref": "#/components/schemas/JobRequest"},
                "examples": JOB_REQUEST_EXAMPLE,
            }
        },
    }
}
"""The OpenAPI request body of ``POST /v1/jobs`` (the route reads the body itself)."""


SCENARIO_MARKERS = frozenset({"targets", "vehicles", "region", "field", "grid", "cost_matrix"})
"""Members of a scenario that a job request never has at its top level."""


def _bare_scenario(data: Any) -> bool:
    """A scenario POSTed as the whole body: it has the scenario's members and no
    ``scenario``; one clear error beats one "Extra inputs" error per member."""
    return (
        isinstance(data, dict) and "scenario" not in data and {"targets", "vehicles"} <= set(data)
    )


def validate_job_request(body: bytes) -> tuple[str, Any]:
    """``("ok", canonical JSON text)`` of a valid JobRequest body, else ``(kind, detail)``
    with kind ``"undecodable"``, ``"invalid"`` (a list of ``{loc, msg, type}``) or
    ``"out_of_range"`` (a message). Plain values only: it runs in a worker process."""
    from driftfleet.schemas.jobs import JobRequest

    too_deep = [
        {
            "loc": ["body"],
            "msg": "JSON nested too deeply (arrays and objects within each other)",
            "type": "json_too_deep",
        }
    ]
    try:
        data = json.loads(body)  # as Starlette parses JSON (NaN tokens reach the schema)
    except json.JSONDecodeError as exc:
        return "invalid", [
            {"loc": ["body", exc.pos], "msg": "JSON decode error", "type": "json_invalid"}
        ]
    except ValueError:  # not UTF-8/16/32 text
        return "undecodable", "There was an error parsing the body"
    except RecursionError:  # json's C parser counts its depth against the recursion limit
        return "invalid", too_deep
    if _bare_scenario(data):
        return "invalid", [
            {
                "loc": ["body", "scenario"],
                "msg": "the body looks like a bare scenario (it has "
                f"{', '.join(sorted(SCENARIO_MARKERS & set(data)))} at the top level): a job "
                'request wraps it, {"scenario": {...}, "algorithm": "dtaa", "seed": 0}',
                "type": "bare_scenario",
            }
        ]
    try:
        return "ok", JobRequest.model_validate(data).model_dump_json()
    except RecursionError:  # a depth json accepted, validated or dumped recursively
        return "invalid", too_deep
    except ValidationError as exc:
        return "invalid", [
            {"loc": ["body", *e.get("loc", ())], "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()
        ]
    except ArithmeticError as exc:
        return "out_of_range", str(exc)


def _validate_and_release(body: bytes) -> tuple[str, Any]:
    """`validate_job_request` in a worker process, then hand the memory it took back to the
    operating system (glibc keeps freed blocks otherwise), so idle processes stay small."""
    try:
        return validate_job_request(body)
    finally:
        gc.collect()
        # Not glibc: no malloc_trim, and freed memory is reused rather than returned.
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)


VALIDATION_NICENESS = 5
"""Validation is bulk work: on a busy machine the API's event loop gets the CPU first."""


def _start_process() -> None:
    """In a fresh validation process: die with the API (Linux; a SIGKILLed API would
    otherwise leave it behind), yield the CPU to the API, and import the schema (the first
    request then waits less)."""
    import os
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    with contextlib.suppress(OSError):
        os.nice(VALIDATION_NICENESS)
    import driftfleet.schemas.jobs  # noqa: F401


class BodyValidator:
    """Validates job bodies: small ones on a thread, large ones in a process pool."""

    def __init__(self, settings: Settings) -> None:
        self.processes = settings.validation_processes
        self.capacity = settings.validation_processes + settings.validation_queue
        self.retry_after_s = settings.retry_after_s
        self.pending = 0
        self.pool: ProcessPoolExecutor | None = None

    def _pool(self) -> ProcessPoolExecutor:
        if self.pool is None:  # created on first use: most apps (and tests) never need it
            # spawn, not fork: the API's process has threads (and Redis sockets) to not copy.
            self.pool = ProcessPoolExecutor(
                self.processes,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_process,
            )
        return self.pool

    async def validate(self, body: bytes) -> str:
        """The canonical JSON text of a valid request; raises the matching HTTP error."""
        if len(body) <= INLINE_MAX_BYTES:
            kind, detail = await anyio.to_thread.run_sync(validate_job_request, body)
        else:
            if self.pending >= self.capacity:
                raise ServiceError(
                    503,
                    "validation_busy",
                    "too many large requests are being validated; retry later",
                    headers={"Retry-After": str(self.retry_after_s)},
                )
            self.pending += 1
            try:
                future = self._pool().submit(_validate_and_release, body)
                kind, detail = await asyncio.wrap_future(future)
            except BrokenProcessPool as exc:
                # A validation process died (e.g. the OOM killer): start afresh next time.
                self._discard_pool()
                raise ServiceError(
                    503,
                    "validation_busy",
                    "request validation was interrupted; retry later",
                    headers={"Retry-After": str(self.retry_after_s)},
                ) from exc
            finally:
                self.pending -= 1
        if kind == "ok":
            return str(detail)
        if kind == "invalid":
            raise RequestValidationError(detail)
        if kind == "out_of_range":
            raise ArithmeticError(detail)
        raise ServiceError(400, "bad_request", str(detail))

    def _discard_pool(self) -> None:
        pool, self.pool = self.pool, None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)

    def close(self) -> None:
        if self.pool is not None:  # wait: the processes exit at once when idle
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


def _is_json(content_type: str | None) -> bool:
    media = (content_type or "").split(";")[0].strip().lower()
    return media == "application/json" or (
        media.startswith("application/") and media.endswith("+json")
    )


async def _job_payload(request: Request) -> str:
    # Reached only after the route's earlier dependencies (the API key) passed, so a
    # refused caller's body is never read. Size, encoding and read deadline: limits.BodyLimits.
    body = await request.body()
    if not _is_json(request.headers.get("content-type")):
        raise RequestValidationError(
            [
                {
                    "loc": ["body"],
                    "msg": "the body must be JSON (Content-Type: application/json)",
                    "type": "content_type",
                }
            ]
        )
    validator: BodyValidator = request.app.state.body_validator
    return await validator.validate(body)


JobPayload = Annotated[str, Depends(_job_payload)]
"""A validated JobRequest body as canonical JSON text: the job's payload."""
