"""The result in the format asked for: GeoJSON (``application/geo+json`` when in WGS 84), the
summary, GPX 1.1 or a QGroundControl plan (geographic results only: 409 otherwise)."""

from __future__ import annotations

from typing import Any

from driftfleet.service.errors import ServiceError
from driftfleet.workers.outputs import exports
from fastapi.responses import JSONResponse, Response

GEOJSON_MEDIA_TYPE = "application/geo+json"
GPX_MEDIA_TYPE = "application/gpx+xml"
EXPORT_CONTENT: dict[str, Any] = {
    GEOJSON_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/FeatureCollection"}},
    GPX_MEDIA_TYPE: {"schema": {"type": "string", "description": "GPX 1.1 document"}},
}
"""What else a 200 result may be: geographic GeoJSON, GPX (QGC plans are JSON)."""


def result_response(result: dict[str, Any], format: str, vehicle: str | None) -> Response:
    """The response for a finished job's ``result`` (the stored FeatureCollection)."""
    # The job layer built (and the tests validate) this document; returning it as a response
    # skips re-validating a possibly large GeoJSON against the declared model on every GET.
    if format == "summary":
        return JSONResponse(result["summary"])
    if format == "geojson":
        geographic = result["summary"].get("crs") == "EPSG:4326"
        return JSONResponse(result, media_type=GEOJSON_MEDIA_TYPE if geographic else None)
    try:
        if format == "gpx":
            return Response(exports.gpx(result), media_type=GPX_MEDIA_TYPE)
        if vehicle is None:
            raise exports.ExportError(
                "format=qgc answers one vehicle's plan: add &vehicle=<id>; routed vehicles: "
                f"{exports.routed_vehicles(result)}"
            )
        return JSONResponse(exports.qgc_plan(result, vehicle))
    except exports.ExportError as exc:
        raise ServiceError(409, "export_unavailable", str(exc)) from None
