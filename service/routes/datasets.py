"""Current datasets: upload a NetCDF file, read back what was found in it."""

from __future__ import annotations

import re
from typing import Any

from driftfleet.schemas.scenario import DATASET_ID_PATTERN
from driftfleet.service.backends import Backend
from driftfleet.service.dataset_readers import DatasetReaders
from driftfleet.service.errors import ServiceError, refuse_unknown_query, responses
from driftfleet.service.security import Owner
from driftfleet.workers.geo import datasets
from driftfleet.workers.geo.netcdf_limits import DatasetLimits
from driftfleet_client.models import DatasetInfo
from fastapi import APIRouter, Depends, Request, Response
from pydantic import ValidationError
from starlette.concurrency import run_in_threadpool

router = APIRouter(
    prefix="/datasets", tags=["datasets"], dependencies=[Depends(refuse_unknown_query)]
)

DATASET_ID = re.compile(DATASET_ID_PATTERN)
_LIMITS = DatasetLimits()
UPLOAD_DESCRIPTION = f"""Stores a NetCDF file of currents and answers what it holds.

The file's header is checked before any of its data is read; past any of these limits the
upload is 422 `dataset_too_large` (defaults; the settings name each):

- grid nodes of one time/depth slice of any variable: {_LIMITS.max_nodes:,}
  (`DRIFTFLEET_DATASET_MAX_NODES`)
- variables, coordinates included: {_LIMITS.max_variables} (`DRIFTFLEET_DATASET_MAX_VARIABLES`)
- length of any dimension: {_LIMITS.max_dimension:,} (`DRIFTFLEET_DATASET_MAX_DIMENSION`)
- time steps: {_LIMITS.max_time_steps:,} (`DRIFTFLEET_DATASET_MAX_TIME_STEPS`)
- decompressed bytes of one HDF5 chunk: {_LIMITS.max_chunk_bytes:,}
  (`DRIFTFLEET_DATASET_MAX_CHUNK_BYTES`)

Reading one file may take 20 s (`DRIFTFLEET_DATASET_READ_TIMEOUT_S`, then 422
`dataset_read_timeout`). Longitudes and latitudes must be finite, latitudes within +-90.
Workers apply the same header limits to the datasets jobs name."""


def _store(request: Request) -> datasets.DatasetStore:
    backend: Backend = request.app.state.backend
    return backend.datasets


HOW_TO_UPLOAD = (
    "send the file's bytes as the body: curl --data-binary @FILE.nc -H 'Content-Type: "
    "application/x-netcdf' .../v1/datasets, or driftfleet datasets upload FILE.nc"
)


def multipart_file(content_type: str, body: bytes) -> bytes:
    """The file of a ``multipart/form-data`` upload (``curl -F file=@x.nc``): the part named
    ``file``, else the only part that carries a file name; 422 saying how to send the bytes
    when there is none or several."""
    from email.parser import BytesParser
    from email.policy import HTTP

    message = BytesParser(policy=HTTP).parsebytes(
        b"Content-Type: " + content_type.encode("latin-1") + b"\r\n\r\n" + body
    )
    parts = list(message.iter_parts()) if message.is_multipart() else []
    named = [p for p in parts if p.get_param("name", header="content-disposition") == "file"]
    files = named or [p for p in parts if p.get_filename()]
    if len(files) != 1:
        message_text = (
            f"a multipart upload must hold one file part (named 'file'), found {len(files)}; "
            + HOW_TO_UPLOAD
        )
        raise ServiceError(
            422,
            "invalid_upload",
            message_text,
            ["body"],
            detail=[{"loc": ["body"], "msg": message_text, "type": "invalid_upload"}],
        )
    payload = files[0].get_payload(decode=True)
    return payload if isinstance(payload, bytes) else b""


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
                422: "Not NetCDF, no recognisable current (the message says what was looked "
                "for), non-finite or out-of-range coordinates, a header declaring more than "
                "a limit (code dataset_too_large), or a read over the time budget (code "
                "dataset_read_timeout)",
                503: "Every dataset reader busy and the waiting line full; retry after "
                "Retry-After seconds",
            },
        ),
    },
    summary="Upload ocean currents (NetCDF classic or NetCDF-4)",
    description=UPLOAD_DESCRIPTION,
    openapi_extra={
        "requestBody": {
            "required": True,
            # application/x-netcdf (the contract's) is accepted just the same; the document
            # names only octet-stream, the binary type client generators understand.
            "description": "The bytes of a NetCDF file (CMEMS, HYCOM, ...), sent as "
            "application/x-netcdf or application/octet-stream; a multipart/form-data upload "
            "(curl -F file=@x.nc) of one file part is accepted too",
            "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}
            },
        }
    },
)
async def upload(request: Request, response: Response, owner: Owner) -> Any:
    data = await request.body()
    content_type = request.headers.get("content-type", "")
    if content_type.lower().startswith("multipart/"):
        data = multipart_file(content_type, data)
    dataset_id = datasets.dataset_id(data)
    # Read in a reader process, within a time budget (service.dataset_readers): the HDF5
    # library never runs in the API's process, and a slow file delays no other upload.
    readers: DatasetReaders = request.app.state.dataset_readers
    try:
        meta = await readers.info(data, dataset_id)
    except ServiceError as exc:
        if "not a readable NetCDF file" in exc.message:
            exc.message += "; " + HOW_TO_UPLOAD
            exc.extra["detail"][0]["msg"] = exc.message
        raise
    try:
        # The answer is validated before anything is stored: what cannot be answered (a NaN
        # bound) is refused now, never stored to fail on every GET.
        answer = DatasetInfo.model_validate(meta)
    except ValidationError as exc:
        message = f"the file's metadata is not valid: {exc.errors()[0].get('msg', '')}"
        raise ServiceError(
            422,
            "invalid_dataset",
            message,
            ["body"],
            detail=[{"loc": ["body"], "msg": message, "type": "invalid_dataset"}],
        ) from None
    await run_in_threadpool(_store(request).put, dataset_id, data, meta, owner)
    response.headers["Location"] = f"/v1/datasets/{dataset_id}"
    return answer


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
