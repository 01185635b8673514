from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response
from fastapi.responses import JSONResponse

from driftfleet.schemas.jobs import ErrorInfo, JobAccepted, JobState, JobStatus
from driftfleet.schemas.result import FeatureCollection, Summary
from driftfleet.service.backends import Backend, JobView
from driftfleet.service.bodies import JOB_REQUEST_BODY, JobPayload
from driftfleet.service.security import Owner

router = APIRouter(prefix="/jobs", tags=["jobs"])

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"description": "Missing or invalid X-API-Key (only when keys are configured)"},
    413: {"description": "Request body over the configured limit"},
    503: {"description": "Queue (Redis) unreachable; retry after Retry-After seconds"},
}


JOB_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
"""What a job id can look like (ours are uuid4 hex); anything else is simply not found."""


def _backend(request: Request) -> Backend:
    backend: Backend = request.app.state.backend
    return backend


def _find(request: Request, job_id: str, owner: str | None, with_result: bool = False) -> JobView:
    view = _backend(request).get(job_id, with_result=with_result) if JOB_ID.match(job_id) else None
    # Another key's job is indistinguishable from a missing one.
    if view is None or view.owner != owner:
        raise HTTPException(404, f"no job {job_id!r}")
    return view


@router.post(
    "",
    status_code=202,
    response_model=JobAccepted,
    responses={
        **ERRORS,
        400: {"description": "Body is not decodable (e.g. not UTF-8)"},
        422: {"description": "Invalid request; detail lists each field path and what is wrong"},
    },
    summary="Submit a scenario to plan and assign",
    openapi_extra=JOB_REQUEST_BODY,
)
def submit(request: Request, response: Response, owner: Owner, job: JobPayload) -> JobAccepted:
    # `owner` before `job`: the key is checked before the body is read; the body arrives
    # validated off the event loop as the job's payload (canonical JSON text).
    job_id = _backend(request).submit(job, owner)
    response.headers["Location"] = f"/v1/jobs/{job_id}"
    return JobAccepted(id=job_id, status=JobState.queued)


@router.get(
    "/{job_id}",
    response_model=JobStatus,
    responses={**ERRORS, 404: {"description": "Unknown job (or another key's)"}},
    summary="Job status and progress",
)
def status(request: Request, job_id: str, owner: Owner) -> JobStatus:
    view = _find(request, job_id, owner)
    return JobStatus(
        id=view.id,
        status=JobState(view.status),
        progress=min(1.0, max(0.0, view.progress)),
        error=ErrorInfo(**view.error) if view.error else None,
    )


@router.get(
    "/{job_id}/result",
    response_model=FeatureCollection | Summary,
    responses={
        **ERRORS,
        404: {"description": "Unknown job (or another key's)"},
        409: {"description": "Job not finished, or failed (detail says which and why)"},
    },
    summary="Routes as GeoJSON (default) or the summary alone",
)
def result(
    request: Request,
    job_id: str,
    owner: Owner,
    format: Annotated[Literal["geojson", "summary"], Query()] = "geojson",
) -> Any:
    view = _find(request, job_id, owner, with_result=True)
    if view.status == "failed":
        raise HTTPException(409, {**(view.error or {}), "status": "failed"})
    if view.status != "succeeded" or view.result is None:
        raise HTTPException(
            409, {"code": "not_ready", "message": f"job is {view.status}", "status": view.status}
        )
    # The job layer built (and the tests validate) this document; returning it as a response
    # skips re-validating a possibly large GeoJSON against the declared model on every GET.
    return JSONResponse(view.result["summary"] if format == "summary" else view.result)
