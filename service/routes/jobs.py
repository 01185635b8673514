from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Annotated, Any

from driftfleet.schemas.jobs import (
    ErrorInfo,
    JobAccepted,
    JobLinks,
    JobList,
    JobState,
    JobStatus,
    ResultFormat,
)
from driftfleet.schemas.result import FeatureCollection, Firmware, QGCPlan, Summary
from driftfleet.service.backends import FINISHED, Backend, IdempotencyConflictError, JobView
from driftfleet.service.bodies import JOB_REQUEST_BODY, JobPayload
from driftfleet.service.errors import ServiceError, refuse_unknown_query, responses
from driftfleet.service.formats import (
    EXPORT_CONTENT,
    GPX_CONTENT,
    GPX_MEDIA_TYPE,
    XML_MEDIA_TYPE,
    result_response,
)
from driftfleet.service.security import Owner
from fastapi import APIRouter, Depends, Header, Query, Request, Response

router = APIRouter(prefix="/jobs", tags=["jobs"], dependencies=[Depends(refuse_unknown_query)])

JOB_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
"""What a job id can look like (ours are uuid4 hex); anything else is simply not found."""
IDEMPOTENCY_KEY = r"^[\x21-\x7e]{1,255}$"
"""Printable ASCII without spaces (a UUID, say), as in the IETF Idempotency-Key draft."""
CURSOR = r"^[0-9]{1,20}-[A-Za-z0-9_-]{1,64}$"
MAX_PAGE = 100

ACCEPTED_HEADERS = {
    "Location": {"description": "The job's URL, /v1/jobs/{id}", "schema": {"type": "string"}},
    "Idempotent-Replayed": {
        "description": "true when a repeated Idempotency-Key answered the job it first created",
        "schema": {"type": "string"},
    },
}


def _backend(request: Request) -> Backend:
    backend: Backend = request.app.state.backend
    return backend


def find(
    request: Request,
    job_id: str,
    owner: str | None,
    with_result: bool = False,
    with_request: bool = False,
) -> JobView:
    """The caller's job ``job_id``, or 404 (also for another API key's job).

    Ownership is checked first, without reading the job: a missing job and another key's take
    the same time to refuse."""
    backend = _backend(request)
    view = (
        backend.get(job_id, with_result=with_result, with_request=with_request)
        if JOB_ID.match(job_id) and backend.owns(job_id, owner)
        else None
    )
    # Another key's job is indistinguishable from a missing one.
    if view is None or view.owner != owner:
        raise ServiceError(404, "job_not_found", f"no job {job_id!r}")
    return view


def require_succeeded(view: JobView) -> dict[str, Any]:
    """The job's result; 409 while it is not finished, or when it failed or was canceled."""
    if view.status in ("failed", "canceled"):
        error = view.error or {"code": view.status, "message": f"job {view.id!r} {view.status}"}
        raise ServiceError(
            409, error["code"], error["message"], error.get("path", ()), job_status=view.status
        )
    if view.status != "succeeded" or view.result is None:
        raise ServiceError(
            409, "not_ready", f"job {view.id!r} is {view.status}", job_status=view.status
        )
    return view.result


def _status(view: JobView) -> JobStatus:
    return JobStatus(
        id=view.id,
        status=JobState(view.status),
        progress=min(1.0, max(0.0, view.progress)),
        error=ErrorInfo(**view.error) if view.error else None,
        created_at=None if view.created is None else datetime.fromtimestamp(view.created, UTC),
        links=JobLinks(result=f"/v1/jobs/{view.id}/result", map=f"/v1/jobs/{view.id}/map"),
    )


@router.post(
    "",
    operation_id="submit_job",
    status_code=202,
    response_model=JobAccepted,
    responses={
        202: {
            "description": "Queued (or, for a repeated Idempotency-Key, the first job)",
            "headers": ACCEPTED_HEADERS,
        },
        **responses(
            400,
            401,
            409,
            413,
            422,
            503,
            descriptions={409: "Idempotency-Key already used with another body"},
        ),
    },
    summary="Submit a scenario to plan and assign",
    openapi_extra=JOB_REQUEST_BODY,
)
def submit(
    request: Request,
    response: Response,
    owner: Owner,
    job: JobPayload,
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            pattern=IDEMPOTENCY_KEY,
            description="Resending the same body with the same key answers the first job instead "
            "of queueing another, for as long as that job is kept; another body is 409. Keys "
            "are per API key",
        ),
    ] = None,
) -> JobAccepted:
    try:
        # `owner` before `job`: the key is checked before the body is read; the body arrives
        # validated off the event loop as the job's payload (canonical JSON text).
        job_id, created = _backend(request).submit(job, owner, idempotency_key)
    except IdempotencyConflictError as exc:
        raise ServiceError(
            409,
            "idempotency_key_reused",
            f"Idempotency-Key {idempotency_key!r} was used for job "
            f"{exc.job_id!r} with another body",
            ["header", "Idempotency-Key"],
        ) from None
    response.headers["Location"] = f"/v1/jobs/{job_id}"
    if not created:
        response.headers["Idempotent-Replayed"] = "true"
    # A repeated key answers the first job as it is now.
    view = None if created else _backend(request).get(job_id)
    return JobAccepted(id=job_id, status=JobState(view.status if view else "queued"))


@router.get(
    "",
    operation_id="list_jobs",
    response_model=JobList,
    responses=responses(401, 422, 503),
    summary="The caller's jobs, newest first, a page at a time",
)
def list_jobs(
    request: Request,
    owner: Owner,
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE, description="Jobs per page")] = 20,
    cursor: Annotated[
        str | None, Query(pattern=CURSOR, description="next_cursor of the previous page")
    ] = None,
) -> JobList:
    views, next_cursor = _backend(request).list_jobs(owner, limit, cursor)
    return JobList(jobs=[_status(v) for v in views], next_cursor=next_cursor)


@router.get(
    "/{job_id}",
    operation_id="get_job",
    response_model=JobStatus,
    responses=responses(401, 404, 503),
    summary="Job status and progress",
)
def status(request: Request, job_id: str, owner: Owner) -> JobStatus:
    return _status(find(request, job_id, owner))


@router.delete(
    "/{job_id}",
    operation_id="cancel_job",
    response_model=JobStatus,
    responses=responses(
        401, 404, 409, 503, descriptions={409: "The job had already succeeded or failed"}
    ),
    summary="Cancel a queued or running job (its status becomes canceled)",
)
def cancel(request: Request, job_id: str, owner: Owner) -> JobStatus:
    view = find(request, job_id, owner)
    if view.status in FINISHED and view.status != JobState.canceled:
        raise ServiceError(
            409, "already_finished", f"job {job_id!r} already {view.status}", job_status=view.status
        )
    after = _backend(request).cancel(job_id) or view
    return _status(after)


@router.get(
    "/{job_id}/result",
    operation_id="get_job_result",
    response_model=FeatureCollection | Summary | QGCPlan,
    responses={
        200: {
            "content": EXPORT_CONTENT,
            "headers": {
                "Content-Disposition": {
                    "description": "attachment; filename=<job>.geojson, <job>-summary.json, "
                    "<job>.gpx or <job>-<vehicle>.plan",
                    "schema": {"type": "string"},
                }
            },
        },
        **responses(
            401,
            404,
            409,
            422,
            503,
            descriptions={
                409: "Job not finished, failed or canceled, or a GPX/QGC export of a local (not "
                "geographic) result (code and job_status say which)"
            },
        ),
    },
    summary="Routes as GeoJSON (default), the summary alone, GPX 1.1 or a QGroundControl plan",
)
def result(
    request: Request,
    job_id: str,
    owner: Owner,
    output: Annotated[ResultFormat, Query(description="The same as format")] = (
        ResultFormat.geojson
    ),
    format: Annotated[ResultFormat | None, Query(include_in_schema=False)] = None,
    vehicle: Annotated[
        str | None, Query(max_length=64, description="output=qgc: whose plan")
    ] = None,
    firmware: Annotated[
        Firmware,
        Query(description="output=qgc: the autopilot the plan is for (its firmwareType)"),
    ] = "ardupilot",
) -> Any:
    # The contract's name is format; output, its documented twin, spares generated clients a
    # parameter that shadows Python's format() (they would call it format_).
    chosen = format if format is not None and "output" not in request.query_params else output
    fc = require_succeeded(find(request, job_id, owner, with_result=True))
    return result_response(fc, chosen.value, vehicle, job_id, firmware)


DOWNLOAD_HEADERS = {
    "Content-Disposition": {
        "description": "attachment; filename=<job>.gpx",
        "schema": {"type": "string"},
    }
}


@router.get(
    "/{job_id}/result.gpx",
    operation_id="get_job_gpx",
    response_class=Response,
    responses={
        200: {"content": GPX_CONTENT, "headers": DOWNLOAD_HEADERS, "description": "GPX 1.1"},
        **responses(
            401,
            404,
            409,
            422,
            503,
            descriptions={409: "Job not finished, failed or canceled, or a local result"},
        ),
    },
    summary="The routes as GPX 1.1 (the same as result?format=gpx, as its own operation)",
)
def result_gpx(
    request: Request,
    job_id: str,
    owner: Owner,
    accept: Annotated[str | None, Header(include_in_schema=False)] = None,
) -> Response:
    # One operation per content family: a generated client parses a response by the first
    # content type it knows, so JSON results and the GPX document cannot share one.
    fc = require_succeeded(find(request, job_id, owner, with_result=True))
    wants_xml = accept is not None and XML_MEDIA_TYPE in accept and GPX_MEDIA_TYPE not in accept
    return result_response(
        fc, "gpx", None, job_id, gpx_media_type=XML_MEDIA_TYPE if wants_xml else GPX_MEDIA_TYPE
    )
