"""Routes for the vehicles' own software: GPX 1.1 (chart plotters, OpenCPN) and QGroundControl
plans (ArduPilot / PX4 boats and drones), from a result FeatureCollection in WGS 84.

Both need positions on the Earth, so they exist only for geographic results (``summary.crs``
"EPSG:4326"); a local result raises `ExportError` saying so (the API answers 409).
"""

from __future__ import annotations

from typing import Any

import numpy as np

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_SURFACE_BOAT = 11
QGC_ALTITUDE_MODE_RELATIVE = 1


class ExportError(ValueError):
    """The result cannot be exported in the asked format (local coordinates, unknown or idle
    vehicle)."""


def _require_geographic(collection: dict[str, Any], what: str) -> None:
    crs = collection.get("summary", {}).get("crs", "local")
    if crs != "EPSG:4326":
        raise ExportError(
            f"{what} needs positions on the Earth, but this result is in local metres "
            '(summary.crs "local"); give the scenario "crs": "EPSG:4326" or an "origin" [lon, lat]'
        )


def _routes(collection: dict[str, Any]) -> list[dict[str, Any]]:
    return [
        f
        for f in collection["features"]
        if f["properties"].get("role") == "route" and f["geometry"]["type"] == "LineString"
    ]


def routed_vehicles(collection: dict[str, Any]) -> list[str]:
    """Ids of the vehicles that have a route, in the result's order."""
    return [f["properties"]["vehicle"] for f in _routes(collection)]


def target_vertices(properties: dict[str, Any]) -> dict[int, str]:
    """Which vertex of a route reaches which target: leg k ends where the ETA equals the sum
    of the first k + 1 leg times (ETAs increase strictly along a route)."""
    eta = np.array([np.inf if t is None else t for t in properties["eta"]], dtype=float)
    out: dict[int, str] = {}
    start = 1
    for target, arrival in zip(
        properties["targets"], np.cumsum(properties["leg_times"]), strict=True
    ):
        index = start + int(np.argmin(np.abs(eta[start:] - arrival)))
        out[index] = target
        start = min(index + 1, eta.size - 1)
    return out


def gpx(collection: dict[str, Any]) -> str:
    """GPX 1.1: one ``<rte>`` per routed vehicle, one ``<rtept>`` per route vertex in order,
    the vertices that reach a target named by its id (the others by their ETA)."""
    import gpxpy.gpx

    _require_geographic(collection, "GPX")
    doc = gpxpy.gpx.GPX()
    doc.creator = "driftfleet"
    doc.name = collection.get("summary", {}).get("algorithm", "driftfleet") + " routes"
    for feature in _routes(collection):
        p = feature["properties"]
        route = gpxpy.gpx.GPXRoute(
            name=p["vehicle"],
            description=f"{p['capability']} at {p['speed']:g} m/s through water; targets "
            f"{' '.join(p['targets'])}; travel time {p['travel_time']:.0f} s",
        )
        names = target_vertices(p)
        for i, (lon, lat) in enumerate(feature["geometry"]["coordinates"]):
            eta = p["eta"][i]
            route.points.append(
                gpxpy.gpx.GPXRoutePoint(
                    latitude=lat,
                    longitude=lon,
                    name=names.get(i, f"{p['vehicle']}-{i}"),
                    comment=None if eta is None else f"ETA {eta:.0f} s",
                )
            )
        doc.routes.append(route)
    return str(doc.to_xml(version="1.1"))


def qgc_plan(collection: dict[str, Any], vehicle: str) -> dict[str, Any]:
    """A QGroundControl ``.plan`` for one vehicle: home at its start, a MAV_CMD_NAV_WAYPOINT
    (``params[4]`` latitude, ``params[5]`` longitude) per later route vertex, cruise speed the
    vehicle's speed through water."""
    _require_geographic(collection, "A QGroundControl plan")
    features = {f["properties"]["vehicle"]: f for f in _routes(collection)}
    if vehicle not in features:
        known = sorted(features)
        raise ExportError(f"vehicle {vehicle!r} has no route; routed vehicles: {known}")
    p = features[vehicle]["properties"]
    coords = features[vehicle]["geometry"]["coordinates"]
    items = [
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": MAV_CMD_NAV_WAYPOINT,
            "doJumpId": k,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            # hold (s), acceptance radius (m), pass radius, yaw (NaN: unchanged), lat, lon, alt
            "params": [0, 0, 0, None, lat, lon, 0],
            "Altitude": 0,
            "AMSLAltAboveTerrain": None,
            "AltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
        }
        for k, (lon, lat) in enumerate(coords[1:], start=1)
    ]
    lon0, lat0 = coords[0]
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "driftfleet",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT_ARDUPILOTMEGA,
            "vehicleType": MAV_TYPE_SURFACE_BOAT,
            "cruiseSpeed": p["speed"],
            "hoverSpeed": p["speed"],
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [lat0, lon0, 0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
