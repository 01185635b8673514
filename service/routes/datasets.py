"""Current datasets: upload a NetCDF file, read back what was found in it."""

from __future__ import annotations

import re
from typing import Any

from driftfleet.schemas.scenario import DATASET_ID_PATTERN
from driftfleet.service.backends import Backend
from driftfleet.service.errors import ServiceError, refuse_unknown_query, responses
from driftfleet.service.security import Owner
from driftfleet.workers.geo import currents, datasets
from driftfleet_client.models import DatasetInfo
from fastapi import APIRouter, Depends, Request, Response
from starlette.concurrency import run_in_threadpool

router = APIRouter(
    prefix="/datasets", tags=["datasets"], dependencies=[Depends(refuse_unknown_query)]
)

DATASET_ID = re.compile(DATASET_ID_PATTERN)


def _store(request: Request) -> datasets.DatasetStore:
    backend: Backend = request.app.state.backend
    return backend.datasets


@router.post(
    "",
    operation_id="upload_dataset",
    status_code=201,
    response_model=DatasetInfo,
    responses={
        201: {
            "description": "Stored (or already stored: the id is the content's hash)",
            "headers": {
                "Location": {
                    "description": "The dataset's URL, /v1/datasets/{id}",
                    "schema": {"type": "string"},
                }
            },
        },
        **responses(
            401,
            413,
            422,
            503,
            descriptions={
                413: "File over DRIFTFLEET_MAX_DATASET_BYTES (default 64 MiB)",
                422: "Not NetCDF, or no recognisable current; the message says what was looked for",
            },
        ),
    },
    summary="Upload ocean currents (NetCDF classic or NetCDF-4)",
    openapi_extra={
        "requestBody": {
            "required": True,
            # application/x-netcdf (the contract's) is accepted just the same; the document
            # names only octet-stream, the binary type client generators understand.
            "description": "The bytes of a NetCDF file (CMEMS, HYCOM, ...), sent as "
            "application/x-netcdf or application/octet-stream",
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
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
        raise ServiceError(
            422,
            exc.code,
            exc.message,
            ["body"],
            detail=[{"loc": ["body"], "msg": exc.message, "type": exc.code}],
        ) from None
    await run_in_threadpool(_store(request).put, dataset_id, data, meta, owner)
    response.headers["Location"] = f"/v1/datasets/{dataset_id}"
    return DatasetInfo.model_validate(meta)


@router.get(
    "/{dataset_id}",
    operation_id="get_dataset",
    response_model=DatasetInfo,
    responses=responses(401, 404, 503, descriptions={404: "Unknown dataset (or another key's)"}),
    summary="What an uploaded dataset holds",
)
def describe(request: Request, dataset_id: str, owner: Owner) -> Any:
    meta = _store(request).meta(dataset_id, owner) if DATASET_ID.match(dataset_id) else None
    if meta is None:
        raise ServiceError(404, "dataset_not_found", f"no dataset {dataset_id!r}")
    return DatasetInfo.model_validate(meta)
