"""The result in the format asked for: GeoJSON (``application/geo+json`` when in WGS 84), the
summary, GPX 1.1 or a QGroundControl plan (geographic results only: 409 otherwise).

Every answer is a download: ``Content-Disposition: attachment`` names the file a browser saves
(``<job>.geojson``, ``<job>-summary.json``, ``<job>.gpx``, ``<job>-<vehicle>.plan``).
"""

from __future__ import annotations

import re
from typing import Any

from driftfleet.service.errors import ServiceError
from driftfleet.workers.outputs import exports
from fastapi.responses import JSONResponse, Response

GEOJSON_MEDIA_TYPE = "application/geo+json"
GPX_MEDIA_TYPE = "application/gpx+xml"
JSON_MEDIA_TYPE = "application/json"


def _ref(name: str) -> dict[str, str]:
    return {"$ref": f"#/components/schemas/{name}"}


XML_MEDIA_TYPE = "text/xml"
GPX_SCHEMA = {"type": "string", "description": "GPX 1.1 document"}
EXPORT_CONTENT: dict[str, Any] = {
    GEOJSON_MEDIA_TYPE: {"schema": _ref("FeatureCollection")},
    GPX_MEDIA_TYPE: {"schema": GPX_SCHEMA},
}
"""What else a 200 result may be beside the JSON forms of the response model (GeoJSON in local
metres, the summary, a QGroundControl plan): GeoJSON in WGS 84, GPX."""
GPX_CONTENT: dict[str, Any] = {
    GPX_MEDIA_TYPE: {"schema": GPX_SCHEMA},
    XML_MEDIA_TYPE: {"schema": GPX_SCHEMA},
}
"""The GPX download: application/gpx+xml, or text/xml when the request's Accept prefers it
(generators that know no GPX type read XML as text)."""
SAFE_NAME = re.compile(r"[^A-Za-z0-9_.-]")


def attachment(filename: str) -> dict[str, str]:
    """The ``Content-Disposition`` header of a download named ``filename`` (reduced to
    characters every browser and shell takes as they are)."""
    return {"Content-Disposition": f'attachment; filename="{SAFE_NAME.sub("_", filename)}"'}


def result_response(
    result: dict[str, Any],
    format: str,
    vehicle: str | None,
    job_id: str = "result",
    firmware: str = exports.DEFAULT_FIRMWARE,
    gpx_media_type: str = GPX_MEDIA_TYPE,
) -> Response:
    """The response for a finished job's ``result`` (the stored FeatureCollection)."""
    # The job layer built (and the tests validate) this document; returning it as a response
    # skips re-validating a possibly large GeoJSON against the declared model on every GET.
    if format == "summary":
        return JSONResponse(result["summary"], headers=attachment(f"{job_id}-summary.json"))
    if format == "geojson":
        geographic = result["summary"].get("crs") == "EPSG:4326"
        return JSONResponse(
            result,
            media_type=GEOJSON_MEDIA_TYPE if geographic else None,
            headers=attachment(f"{job_id}.geojson"),
        )
    try:
        if format == "gpx":
            return Response(
                exports.gpx(result), media_type=gpx_media_type, headers=attachment(f"{job_id}.gpx")
            )
        if vehicle is None:
            raise exports.ExportError(
                "format=qgc answers one vehicle's plan: add &vehicle=<id>; routed vehicles: "
                f"{exports.routed_vehicles(result)}"
            )
        return JSONResponse(
            exports.qgc_plan(result, vehicle, firmware),
            headers=attachment(f"{job_id}-{vehicle}.plan"),
        )
    except exports.ExportError as exc:
        raise ServiceError(409, "export_unavailable", str(exc)) from None
