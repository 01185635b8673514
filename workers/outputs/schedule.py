"""Scheduled route properties: waits at targets, release times and ``eta_utc``.

`workers.outputs.geojson.feature_collection` times a route from 0 with travel and service
only. A scheduled mission (time windows, launch times, a ``start_time``) shifts those times:
the vehicle sets off at its release time and holds station at a target until its window
opens. :func:`apply_schedule` rewrites the route properties of a built collection in place:
``eta`` (seconds after the mission start), ``arrival``, ``departure``, ``travel_time`` (the
route's duration: finish less departure, waits included), adds ``waits`` per visited target
and, when the mission has a ``start_time``, ``eta_utc`` per waypoint.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from datetime import datetime
from typing import Any

from driftfleet.schemas.scenario import instant_after


def shifted_eta(
    eta: Sequence[float | None],
    departures: Sequence[float],
    waits: Sequence[float],
    release: float,
) -> list[float | None]:
    """Waypoint ETAs timed from 0 without waits (``eta``), shifted by the release time and by
    the waits at every target the waypoint comes after (its unshifted ``departures``): a
    target's own joint keeps its arrival, the wait comes after it."""
    out: list[float | None] = []
    for e in eta:
        if e is None:
            out.append(None)
            continue
        held = sum(w for d, w in zip(departures, waits, strict=True) if d < e)
        out.append(release + e + held)
    return out


def apply_schedule(
    collection: dict[str, Any],
    waits: Mapping[str, Sequence[float]],
    releases: Mapping[str, float],
    start_time: datetime | None = None,
) -> dict[str, Any]:
    """Shift the route properties of ``collection`` by each vehicle's release time and waits
    (module docstring) and add ``waits`` and, with a ``start_time``, ``eta_utc``.

    Parameters
    ----------
    collection : dict
        A FeatureCollection from `feature_collection`, before or after conversion to WGS 84.
    waits : mapping
        Vehicle id -> seconds held at each visited target, in visiting order (from
        ``driftfleet.workers.assignment.solution.route_schedule(...).waits``).
    releases : mapping
        Vehicle id -> seconds after the mission start at which it sets off.
    start_time : datetime, optional
        The mission start; adds ``eta_utc`` (RFC 3339 UTC) beside every ``eta``.

    Returns
    -------
    dict
        ``collection``, changed in place.
    """
    for feature in collection["features"]:
        props = feature["properties"]
        if props.get("role") != "route":
            continue
        vehicle = props["vehicle"]
        held = [float(w) for w in waits.get(vehicle, [0.0] * len(props["targets"]))]
        release = float(releases.get(vehicle, 0.0))
        arrival = [float(a) for a in props.get("arrival", [])]
        departure = [float(d) for d in props.get("departure", [])]
        props["eta"] = shifted_eta(props["eta"], departure, held, release)
        before = [release + sum(held[:i]) for i in range(len(held))]
        props["arrival"] = [a + b for a, b in zip(arrival, before, strict=True)]
        props["departure"] = [d + b + w for d, b, w in zip(departure, before, held, strict=True)]
        props["travel_time"] = float(props["travel_time"]) + sum(held)
        props["waits"] = held
        if start_time is not None:
            props["eta_utc"] = [instant_after(start_time, e) for e in props["eta"]]
    return collection
