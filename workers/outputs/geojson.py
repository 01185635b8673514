"""Route GeoJSON (RFC 7946) from planned legs: a LineString per vehicle route, a Point per target.

Coordinates are local metres (x east, y north); the summary's ``units`` and ``crs`` members
say so, as RFC 7946 section 4 allows by prior arrangement. For geographic scenarios the
pipeline then converts every coordinate to WGS 84 (`workers.geo.to_wgs84`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from driftfleet.workers.planning import Route


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    return [float(x) if math.isfinite(x) else None for x in values]


def join_legs(
    legs: Sequence[Route], waits: Sequence[float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One polyline from consecutive legs: shared joints appear once, ETAs accumulate, and
    ``waits[k]`` seconds (the service at the end of leg ``k``) pass before leg ``k + 1``; the
    joint's ETA is the arrival."""
    points: list[np.ndarray] = []
    etas: list[np.ndarray] = []
    headings: list[np.ndarray] = []
    offset = 0.0
    for k, leg in enumerate(legs):
        start = 0 if k == 0 else 1
        if k > 0:
            # The joint's heading is that of the next leg's first segment.
            headings[-1][-1] = leg.heading[0]
        points.append(leg.points[start:])
        etas.append(leg.eta[start:] + offset)
        headings.append(np.array(leg.heading[start:], dtype=float))
        offset += leg.travel_time + (waits[k] if waits is not None else 0.0)
    return np.concatenate(points), np.concatenate(etas), np.concatenate(headings)


def distinct_waypoints(
    points: np.ndarray, eta: np.ndarray, heading: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Waypoints without repeats: a zero-length leg (a target at the vehicle's own position, or
    two targets at one spot) would give a LineString with a zero-length segment, or of one
    repeated position, which is no valid geometry. Of a run of repeats the last stays: its ETA
    is when the vehicle leaves the spot, its heading that of the segment that leaves it."""
    keep = np.ones(len(points), dtype=bool)
    keep[:-1] = np.any(points[:-1] != points[1:], axis=1)
    return points[keep], eta[keep], heading[keep]


def feature_collection(
    vehicles: Sequence[dict[str, Any]],
    targets: Sequence[dict[str, Any]],
    legs: Sequence[Sequence[Route]],
    routes: Sequence[Sequence[int]],
    summary: dict[str, Any],
) -> dict[str, Any]:
    """Assemble the contract's FeatureCollection.

    ``vehicles`` and ``targets`` are the scenario's wire dicts; ``legs[k]`` are vehicle k's
    planned legs in order (one per target, then the leg to its ``end`` if it has one) and
    ``routes[k]`` its ordered target indices. ETAs include the targets' service times;
    ``arrival`` and ``departure`` give them per visited target, and ``travel_time`` is the
    route's whole duration (travel and service, up to the arrival at ``end`` if any).
    """
    features: list[dict[str, Any]] = []
    visited_by: list[dict[str, str]] = [{} for _ in targets]
    for k, vehicle in enumerate(vehicles):
        for j in routes[k]:
            visited_by[j][vehicle["capability"]] = vehicle["id"]
        properties: dict[str, Any] = {
            "role": "route",
            "vehicle": vehicle["id"],
            "capability": vehicle["capability"],
            "speed": vehicle.get("speed", 1.0),
            "platform": vehicle.get("platform", "surface"),
            "targets": [targets[j]["id"] for j in routes[k]],
        }
        if legs[k]:
            service = [float(targets[j].get("service_time", 0.0)) for j in routes[k]]
            waits = service + [0.0] * (len(legs[k]) - len(service))
            points, eta, heading = join_legs(legs[k], waits)
            properties["travel_time"] = float(eta[-1]) + waits[-1]
            arrival = (
                np.cumsum(
                    [0.0] + [leg.travel_time + w for leg, w in zip(legs[k], waits, strict=True)]
                )[1:]
                - waits
            )
            properties["arrival"] = [float(a) for a in arrival[: len(service)]]
            properties["departure"] = [float(a + w) for a, w in zip(arrival, service, strict=False)]
            points, eta, heading = distinct_waypoints(points.round(6), eta, heading)
            geometry = (
                {"type": "LineString", "coordinates": points.tolist()}
                if len(points) > 1
                else {"type": "Point", "coordinates": points[0].tolist()}
            )
            properties["eta"] = _finite_or_none(eta)
            properties["heading"] = _finite_or_none(heading)
            properties["leg_times"] = [float(leg.travel_time) for leg in legs[k]]
        else:
            # An idle vehicle has no route; a LineString needs two positions (RFC 7946 3.1.4).
            geometry = {"type": "Point", "coordinates": list(map(float, vehicle["position"]))}
            properties["role"] = "idle_vehicle"
            properties["travel_time"] = 0.0
        features.append(
            {"type": "Feature", "id": vehicle["id"], "geometry": geometry, "properties": properties}
        )
    for j, target in enumerate(targets):
        features.append(
            {
                "type": "Feature",
                "id": target["id"],
                "geometry": {"type": "Point", "coordinates": list(map(float, target["position"]))},
                "properties": {
                    "role": "target",
                    "target": target["id"],
                    "demands": list(target["demands"]),
                    "visited_by": visited_by[j],
                },
            }
        )
    return {"type": "FeatureCollection", "features": features, "summary": summary}
