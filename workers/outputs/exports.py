"""Routes for the vehicles' own software: GPX 1.1 (chart plotters, OpenCPN) and QGroundControl
plans (ArduPilot / PX4 boats, submarines and drones), from a result FeatureCollection in WGS 84.

Both need positions on the Earth, so they exist only for geographic results (``summary.crs``
"EPSG:4326"); a local result raises `ExportError` saying so (the API answers 409).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

import numpy as np

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
QGC_ALTITUDE_MODE_RELATIVE = 1
QGC_PLAN_VERSION = 1
"""``version`` of a QGroundControl ``.plan`` file (PlanMasterController reads 1)."""
QGC_MISSION_VERSION = 2
"""``mission.version``: the JSON item format QGroundControl's MissionController loads."""
QGC_FENCE_VERSION = 2
QGC_RALLY_VERSION = 2
FIRMWARE_TYPES = {"ardupilot": 3, "px4": 12}
"""MAV_AUTOPILOT of ``?firmware=``: ARDUPILOTMEGA 3, PX4 12."""
DEFAULT_FIRMWARE = "ardupilot"
VEHICLE_TYPES = {"surface": 11, "underwater": 12, "multirotor": 2, "fixed_wing": 1}
"""MAV_TYPE of a vehicle's ``platform``: SURFACE_BOAT 11, SUBMARINE 12, QUADROTOR 2,
FIXED_WING 1."""
DEFAULT_PLATFORM = "surface"
GPX_NAMESPACE = "http://www.topografix.com/GPX/1/1"


class ExportError(ValueError):
    """The result cannot be exported in the asked format (local coordinates, unknown or idle
    vehicle, unknown firmware)."""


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


def _targets(collection: dict[str, Any]) -> list[dict[str, Any]]:
    return [f for f in collection["features"] if f["properties"].get("role") == "target"]


def routed_vehicles(collection: dict[str, Any]) -> list[str]:
    """Ids of the vehicles that have a route, in the result's order."""
    return [f["properties"]["vehicle"] for f in _routes(collection)]


def arrivals(properties: dict[str, Any]) -> list[float]:
    """When the route reaches each of its targets, s after the start.

    ``arrival`` says so directly; results stored before it existed have only ``leg_times``,
    whose first legs (one per target; a last one may lead on to the recovery point) end at the
    targets when no service time delays them."""
    if properties.get("arrival") is not None:
        return [float(a) for a in properties["arrival"]]
    n = len(properties["targets"])
    return [float(a) for a in np.cumsum(properties["leg_times"][:n])]


def target_vertices(properties: dict[str, Any]) -> dict[int, list[str]]:
    """Which vertex of a route reaches which targets.

    A route's ETAs increase along it, and a target's vertex is the first one reached at its
    arrival or later: its ETA is the arrival, or when the vehicle sets off again where it
    holds station there for the current (a route in time; the waypoints before it all come
    sooner). The search for each target starts at the previous target's vertex, since two
    targets at one spot share a vertex (repeated positions are merged). The route may run on
    past its last target to a recovery point: that leg reaches no target."""
    eta = np.array([np.inf if t is None else t for t in properties["eta"]], dtype=float)
    out: dict[int, list[str]] = {}
    start = min(1, eta.size - 1)
    for target, arrival in zip(properties["targets"], arrivals(properties), strict=True):
        reached = np.flatnonzero(eta[start:] >= arrival - 1e-6 * max(1.0, abs(arrival)))
        index = start + int(
            reached[0] if reached.size else np.argmin(np.abs(eta[start:] - arrival))
        )
        out.setdefault(index, []).append(target)
        start = index
    return out


def _has_recovery(properties: dict[str, Any]) -> bool:
    """Whether the route's last leg leads to a recovery point (one leg more than targets)."""
    return len(properties.get("leg_times") or []) > len(properties["targets"])


def _instant(text: str | None) -> datetime | None:
    return None if text is None else datetime.fromisoformat(text.replace("Z", "+00:00"))


def gpx(collection: dict[str, Any]) -> str:
    """GPX 1.1: one ``<wpt>`` per target (``<name>`` its id, ``<desc>`` its demands), one
    ``<rte>`` per routed vehicle with one ``<rtept>`` per route vertex in order; the vertices
    that reach targets are named by their ids, a recovery point ``<vehicle>-end``, the others
    ``<vehicle>-<index>``; each carries its ``<time>`` when the route has ``eta_utc``."""
    import gpxpy.gpx

    _require_geographic(collection, "GPX")
    doc = gpxpy.gpx.GPX()
    doc.creator = "driftfleet"
    doc.name = collection.get("summary", {}).get("algorithm", "driftfleet") + " routes"
    for feature in _targets(collection):
        p = feature["properties"]
        lon, lat = feature["geometry"]["coordinates"][:2]
        visited = ", ".join(f"{cap} by {v}" for cap, v in sorted(p.get("visited_by", {}).items()))
        doc.waypoints.append(
            gpxpy.gpx.GPXWaypoint(
                latitude=lat,
                longitude=lon,
                name=p["target"],
                description=" ".join(p["demands"]),
                comment=f"visited: {visited}" if visited else None,
                type="target",
            )
        )
    for feature in _routes(collection):
        p = feature["properties"]
        route = gpxpy.gpx.GPXRoute(
            name=p["vehicle"],
            description=f"{p['capability']} at {p['speed']:g} m/s through water; targets "
            f"{' '.join(p['targets'])}; travel time {p['travel_time']:.0f} s",
        )
        names = target_vertices(p)
        coords = feature["geometry"]["coordinates"]
        eta_utc = p.get("eta_utc") or [None] * len(coords)
        last = len(coords) - 1
        for i, (lon, lat) in enumerate(coords):
            eta = p["eta"][i]
            if i in names:
                name = " ".join(names[i])
            elif i == last and _has_recovery(p):
                name = f"{p['vehicle']}-end"
            else:
                name = f"{p['vehicle']}-{i}"
            route.points.append(
                gpxpy.gpx.GPXRoutePoint(
                    latitude=lat,
                    longitude=lon,
                    time=_instant(eta_utc[i]),
                    name=name,
                    comment=None if eta is None else f"ETA {eta:.0f} s",
                )
            )
        doc.routes.append(route)
    return str(doc.to_xml(version="1.1"))


def _holds(properties: dict[str, Any]) -> dict[int, float]:
    """Seconds to hold at each vertex that serves targets: departure less arrival (waits and
    service), or, where the vehicle then holds station for the current (a route in time), until
    it sets off again: the vertex's ETA."""
    arrival = properties.get("arrival") or []
    departure = properties.get("departure") or []
    eta = properties["eta"]
    vertices = target_vertices(properties)
    order = {t: k for k, t in enumerate(properties["targets"])}
    out: dict[int, float] = {}
    for index, targets in vertices.items():
        timed = [order[t] for t in targets if order[t] < min(len(arrival), len(departure))]
        held = sum(float(departure[k]) - float(arrival[k]) for k in timed)
        if timed and eta[index] is not None:
            held = max(held, float(eta[index]) - min(float(arrival[k]) for k in timed))
        out[index] = max(0.0, held)
    return out


def qgc_plan(
    collection: dict[str, Any], vehicle: str, firmware: str = DEFAULT_FIRMWARE
) -> dict[str, Any]:
    """A QGroundControl ``.plan`` for one vehicle.

    Home (``plannedHomePosition``) is its start; a MAV_CMD_NAV_WAYPOINT follows per later
    route vertex (``params[4]`` latitude, ``params[5]`` longitude), holding at a target for
    its service time (``params[0]``, s) and ending at the recovery point when the vehicle has
    one. ``vehicleType`` follows the vehicle's ``platform``, ``firmwareType`` the
    ``firmware`` ("ardupilot" or "px4"); cruise speed is its speed through water.

    Raises
    ------
    ExportError
        A local result, a vehicle without a route, or an unknown firmware.
    """
    _require_geographic(collection, "A QGroundControl plan")
    if firmware not in FIRMWARE_TYPES:
        raise ExportError(f"firmware {firmware!r} is not one of {sorted(FIRMWARE_TYPES)}")
    features = {f["properties"]["vehicle"]: f for f in _routes(collection)}
    if vehicle not in features:
        known = sorted(features)
        raise ExportError(f"vehicle {vehicle!r} has no route; routed vehicles: {known}")
    p = features[vehicle]["properties"]
    coords = features[vehicle]["geometry"]["coordinates"]
    holds = _holds(p)
    items = [
        {
            "type": "SimpleItem",
            "autoContinue": True,
            "command": MAV_CMD_NAV_WAYPOINT,
            "doJumpId": k,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            # hold (s), acceptance radius (m), pass radius, yaw (null: unchanged), lat, lon, alt
            "params": [holds.get(k, 0.0), 0, 0, None, lat, lon, 0],
            "Altitude": 0,
            "AMSLAltAboveTerrain": None,
            "AltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
        }
        for k, (lon, lat) in enumerate(coords[1:], start=1)
    ]
    lon0, lat0 = coords[0]
    platform = p.get("platform") or DEFAULT_PLATFORM
    return {
        "fileType": "Plan",
        "version": QGC_PLAN_VERSION,
        "groundStation": "driftfleet",
        "mission": {
            "version": QGC_MISSION_VERSION,
            "firmwareType": FIRMWARE_TYPES[firmware],
            "vehicleType": VEHICLE_TYPES.get(platform, VEHICLE_TYPES[DEFAULT_PLATFORM]),
            "cruiseSpeed": p["speed"],
            "hoverSpeed": p["speed"],
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [lat0, lon0, 0],
            "items": items,
        },
        "geoFence": {"version": QGC_FENCE_VERSION, "circles": [], "polygons": []},
        "rallyPoints": {"version": QGC_RALLY_VERSION, "points": []},
    }
