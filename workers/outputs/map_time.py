"""Time on the job map: where each vehicle is at a time, and when the current is drawn.

A route's waypoints carry ``eta`` (seconds after the mission start), but a waypoint's ETA
alone misses the time spent still: at a target the joint keeps its arrival and the service
(and a scheduled wait) comes after it, and a leg that holds station in a moving current keeps
only its set-off (`geojson.distinct_waypoints` drops the repeated point). A **track** puts the
stays back from the route's ``arrival`` and ``departure`` per target, so a vehicle's position at
``t`` is plain linear interpolation along it, the same in Python (`position_at`, for
``driftfleet plot --at``) and in the page's script (``positionAt`` in map.js).

A current that changes in time is drawn as **frames**: the same lattice sampled at a few
times spanning the mission (`frame_times`). The field is linear in time between its own
times, so frames at those times (and at both ends) let the page interpolate the current at any
``t`` exactly; a field with more times than `MAX_FRAMES` inside the mission is sampled at
`MAX_FRAMES` even times instead, and the page's interpolation between them is then an
approximation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

MAX_FRAMES = 48
"""Frames of a current that changes in time on one map: with at most 21 x 21 arrows each, the
page carries at most 48 x 441 vectors (about 0.3 MB of JSON)."""
FRAME_DIGITS = 4
"""Decimals of a frame's components (0.1 mm/s: far below what an arrow shows)."""


def track(properties: dict[str, Any], line: Sequence[Sequence[float]]) -> dict[str, Any] | None:
    """The route as ``{"times", "points"}``: its waypoints at their ETAs, with the stays at
    each visited target (from its ``arrival`` to its ``departure``) put back. Times never
    decrease. None when the route has no per-waypoint ETAs."""
    eta = properties.get("eta")
    if not eta or len(eta) != len(line):
        return None
    times: list[float] = []
    points: list[list[float]] = []
    waypoints = [(float(e), list(map(float, p[:2]))) for e, p in zip(eta, line, strict=True)]
    waypoints = [(e, p) for e, p in waypoints if np.isfinite(e)]
    if not waypoints:
        return None
    arrival = [float(a) for a in properties.get("arrival") or []]
    departure = [float(d) for d in properties.get("departure") or []]
    stays = list(zip(arrival, departure, strict=False))
    # Stop k is the first waypoint (from the last stop's on) whose ETA reaches its arrival:
    # the joint (ETA = arrival) or, when the stay was dropped as a repeat, the set-off.
    before: dict[int, float] = {}
    after: dict[int, float] = {}
    i = 0
    for a, d in stays:
        tol = 1e-6 * max(1.0, abs(a))
        while i < len(waypoints) - 1 and waypoints[i][0] < a - tol:
            i += 1
        e = waypoints[i][0]
        if e > a:
            before[i] = min(before.get(i, a), a)
        if d > e:
            after[i] = max(after.get(i, d), d)
    for k, (e, p) in enumerate(waypoints):
        if k in before and (not times or before[k] >= times[-1]):
            times.append(before[k])
            points.append(p)
        if times and e < times[-1]:  # a waypoint ETA before a stay's end: keep time monotone
            e = times[-1]
        times.append(e)
        points.append(p)
        if k in after:
            times.append(after[k])
            points.append(p)
    return {"times": [round(t, 3) for t in times], "points": points}


def position_at(
    route_track: dict[str, Any] | None, start: Sequence[float], t: float
) -> list[float]:
    """Where a vehicle is ``t`` seconds after the start: linear along its track between the two
    entries around ``t``, at its first point before the track begins and its last after it
    ends; at ``start`` without a track (an idle vehicle)."""
    if route_track is None:
        return [float(start[0]), float(start[1])]
    times = route_track["times"]
    points = route_track["points"]
    # The last entry at or before t: a stay (two entries at one place) holds the vehicle there,
    # and at an instant listed twice the later entry wins, as in map.js.
    k = int(np.searchsorted(times, t, side="right")) - 1
    if k < 0:
        return list(points[0])
    if k >= len(times) - 1:
        return list(points[-1])
    a, b = times[k], times[k + 1]
    w = (t - a) / (b - a)  # b > a: k is the last entry at or before t < b
    p, q = points[k], points[k + 1]
    return [p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])]


def finish(tracks: Sequence[dict[str, Any] | None]) -> float:
    """The latest time on any track (0 without one): the end of the mission on the map."""
    ends = [t["times"][-1] for t in tracks if t is not None]
    return max([0.0, *ends])


def frame_times(knots: Sequence[float], end: float) -> list[float]:
    """When to draw a current with its own times ``knots``: the mission start, every knot
    inside the mission, and its end; `MAX_FRAMES` even times over [0, end] when that is more.
    One frame at the start for a current that does not change (one knot) or a mission that
    takes no time."""
    if len(knots) < 2 or end <= 0:
        return [0.0]
    inner = [float(k) for k in knots if 0.0 < k < end]
    times = [0.0, *inner, float(end)]
    if len(times) > MAX_FRAMES:
        times = np.linspace(0.0, float(end), MAX_FRAMES).tolist()
    return times


def interpolate(knots: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """``values[k]`` hold at ``knots[k]`` (increasing): linear between two, held before the
    first and after the last (as `planning.TimeVaryingField.sample_at`)."""
    k1 = int(np.searchsorted(knots, t, side="right"))
    if k1 == 0:
        return values[0]
    if k1 >= len(knots):
        return values[-1]
    k0 = k1 - 1
    w = (t - knots[k0]) / (knots[k1] - knots[k0])
    return (1.0 - w) * values[k0] + w * values[k1]
