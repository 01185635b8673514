"""Current datasets: upload a NetCDF file, read back what was found in it."""

from __future__ import annotations

import re
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from driftfleet.schemas.scenario import DATASET_ID_PATTERN
from driftfleet.service.backends import Backend
from driftfleet.service.routes.jobs import ERRORS
from driftfleet.service.security import Owner
from driftfleet.workers import currents, datasets
from driftfleet_client.models import DatasetInfo

router = APIRouter(prefix="/datasets", tags=["datasets"])

DATASET_ID = re.compile(DATASET_ID_PATTERN)


def _store(request: Request) -> datasets.DatasetStore:
    backend: Backend = request.app.state.backend
    return backend.datasets


@router.post(
    "",
    status_code=201,
    response_model=DatasetInfo,
    responses={
        **ERRORS,
        413: {"description": "File over DRIFTFLEET_MAX_DATASET_BYTES (default 64 MiB)"},
        422: {"description": "Not NetCDF, or no recognisable current; detail says what was "
              "looked for"},
    },
    summary="Upload ocean currents (NetCDF classic or NetCDF-4)",
    openapi_extra={
        "requestBody": {
            "required": True,
            "description": "The bytes of a NetCDF file (CMEMS, HYCOM, ...)",
            "content": {media: {"schema": {"type": "string", "format": "binary"}}
                        for media in ("application/x-netcdf", "application/octet-stream")},
        }
    },
)
async def upload(request: Request, response: Response, owner: Owner) -> Any:
    data = await request.body()
    dataset_id = datasets.dataset_id(data)
    try:
        # Decoding a NetCDF file takes a while: off the event loop.
        meta = await run_in_threadpool(currents.info, data, dataset_id)
    except currents.DatasetError as exc:
        return JSONResponse({"detail": [{"loc": ["body"], "msg": exc.message,
                                         "type": exc.code}]}, status_code=422)
    await run_in_threadpool(_store(request).put, dataset_id, data, meta, owner)
    response.headers["Location"] = f"/v1/datasets/{dataset_id}"
    return DatasetInfo.model_validate(meta)


@router.get(
    "/{dataset_id}",
    response_model=DatasetInfo,
    responses={**ERRORS, 404: {"description": "Unknown dataset (or another key's)"}},
    summary="What an uploaded dataset holds",
)
def describe(request: Request, dataset_id: str, owner: Owner) -> Any:
    meta = _store(request).meta(dataset_id, owner) if DATASET_ID.match(dataset_id) else None
    if meta is None:
        raise HTTPException(404, f"no dataset {dataset_id!r}")
    return DatasetInfo.model_validate(meta)
