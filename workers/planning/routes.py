"""Route geometry: the polyline a vehicle follows on one leg, with ETAs and headings."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError, point
from driftfleet.workers.planning.anyangle import AnyAngleGrid, leg_route, out_leg_route
from driftfleet.workers.planning.kinematics import heading as heading_of
from driftfleet.workers.planning.kinematics import move_headings
from driftfleet.workers.planning.planner import Planner, leg_choices
from driftfleet.workers.planning.time_to_go import TargetFields

#: Relative tolerance below which consecutive moves count as collinear (same direction).
COLLINEAR_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Route:
    """One leg as waypoints.

    Attributes
    ----------
    points : ndarray, shape (w, 2)
        From the exact start to the exact end; collinear runs merged.
    eta : ndarray, shape (w,)
        Seconds from the leg start; ``eta[0] = 0``, ``eta[-1] = travel_time``.
    heading : ndarray, shape (w,)
        Heading through the water ``psi`` (rad, eq. 1) to steer on the segment starting at
        each waypoint; NaN at the last waypoint, and everywhere for ``straight_route``.
        In a varying field the heading is exact at the start of its segment; a vehicle
        re-solves eq. (1) as the current changes along a long merged segment.
    travel_time : float
    """

    points: np.ndarray
    eta: np.ndarray
    heading: np.ndarray
    travel_time: float


def _dedupe(points: np.ndarray) -> np.ndarray:
    """Indices of the waypoints left after dropping zero-length moves (keeps the first)."""
    step = np.any(np.abs(np.diff(points, axis=0)) > 1e-12, axis=1)
    keep = np.concatenate([[0], 1 + np.flatnonzero(step)]).astype(np.intp)
    # The exact end must survive even when it (nearly) coincides with the point before it.
    if keep.shape[0] == 1:
        return np.array([0, points.shape[0] - 1], dtype=np.intp)
    keep[-1] = points.shape[0] - 1
    return keep


def _merge_collinear(points: np.ndarray) -> np.ndarray:
    """Indices of the waypoints to keep: the ends and every turn of the polyline."""
    if points.shape[0] <= 2:
        return np.arange(points.shape[0], dtype=np.intp)
    u = points[1:-1] - points[:-2]
    v = points[2:] - points[1:-1]
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    scale = np.hypot(u[:, 0], u[:, 1]) * np.hypot(v[:, 0], v[:, 1])
    straight = (np.abs(cross) <= COLLINEAR_TOLERANCE * scale) & (np.einsum("ij,ij->i", u, v) > 0)
    inner = 1 + np.flatnonzero(~straight)
    return np.concatenate([[0], inner, [points.shape[0] - 1]]).astype(np.intp)


def route(
    graph: Planner, fields: TargetFields, target_index: int, start_point: np.ndarray
) -> Route:
    """The leg from ``start_point`` to target ``target_index`` of ``fields``.

    Follows the same start join as ``times_from`` and then ``next_hop``; the ETA of each
    waypoint is ``travel_time`` minus the time to go from it, so ``eta[-1]`` equals the
    matrix entry exactly.

    Raises
    ------
    PlanningError
        If the target cannot be reached from ``start_point`` (path ``("targets",
        target_index)``).
    """
    start = np.asarray(start_point, dtype=float).reshape(1, 2)
    if isinstance(graph, AnyAngleGrid):
        return _anyangle_route(graph, fields, target_index, start[0])
    one = TargetFields(
        fields.times[target_index : target_index + 1],
        fields.next_hop[target_index : target_index + 1],
        fields.points[target_index : target_index + 1],
    )
    choice = leg_choices(graph, one, start)
    total = float(choice.times[0, 0])
    end = fields.points[target_index]
    if not np.isfinite(total):
        raise _unreachable(target_index, end, start[0])
    pts = [start[0]]
    etas = [0.0]
    if not choice.direct[0, 0]:
        vertex = int(choice.first_vertex[0, 0])
        times = one.times[0]
        hops = one.next_hop[0]
        limit = graph.n_free + 1
        while vertex >= 0:
            pts.append(graph.centres[vertex])
            etas.append(total - float(times[vertex]))
            vertex = int(hops[vertex])
            limit -= 1
            if limit < 0:  # a cycle would be a bug in the predecessor tree
                raise AssertionError("next_hop does not lead to the target")
    pts.append(end)
    etas.append(total)
    raw = np.asarray(pts, dtype=float)
    raw_eta = np.asarray(etas)
    nonzero = _dedupe(raw)
    raw, raw_eta = raw[nonzero], raw_eta[nonzero]
    if np.all(np.abs(raw[-1] - raw[0]) <= 1e-12) and raw.shape[0] == 2:  # start ~ end
        return Route(raw, np.array([0.0, total]), np.full(2, np.nan), total)
    raw_eta[-1] = total
    keep = _merge_collinear(raw)
    points, eta = raw[keep], raw_eta[keep]
    heading = np.full(points.shape[0], np.nan)
    # Each segment's heading comes from its first raw move: where the vehicle sets it.
    first = keep[:-1]
    heading[:-1] = move_headings(raw[first], raw[first + 1], graph.spec.field, graph.speed)
    return Route(points, eta, heading, total)


def _unreachable(target_index: int, end: np.ndarray, start: np.ndarray) -> PlanningError:
    return PlanningError(
        f"target {target_index} at {point(end)} cannot be reached from {point(start)}",
        ("targets", int(target_index)),
    )


def _anyangle_route(
    grid: AnyAngleGrid, fields: TargetFields, target_index: int, start: np.ndarray
) -> Route:
    """The any-angle leg: the refined waypoints ``times_from`` timed, ETAs summed along."""
    points, seg = leg_route(
        grid,
        fields.times[target_index : target_index + 1],
        fields.next_hop[target_index : target_index + 1],
        fields.points[target_index : target_index + 1],
        0,
        start,
    )
    if points.shape[0] == 0:
        raise _unreachable(target_index, fields.points[target_index], start)
    return _timed_route(grid, points, seg)


def route_from(
    grid: AnyAngleGrid, fields: TargetFields, origin_index: int, end_point: np.ndarray
) -> Route:
    """The leg from origin ``origin_index`` of the forward ``fields`` (``origin_fields``) to
    ``end_point``: exactly the computation ``times_to`` timed, so ``travel_time`` equals that
    matrix entry.

    Raises
    ------
    PlanningError
        If ``end_point`` cannot be reached (path ``("targets", origin_index)``: the caller
        knows which target it is).
    """
    end = np.asarray(end_point, dtype=float).reshape(2)
    points, seg = out_leg_route(
        grid,
        fields.times[origin_index : origin_index + 1],
        fields.next_hop[origin_index : origin_index + 1],
        fields.points[origin_index : origin_index + 1],
        0,
        end,
    )
    if points.shape[0] == 0:
        raise _unreachable(origin_index, end, fields.points[origin_index])
    return _timed_route(grid, points, seg)


def _timed_route(grid: AnyAngleGrid, points: np.ndarray, seg: np.ndarray) -> Route:
    """A route from refined waypoints and their segment times: ETAs summed along (see
    `waypoint_route`), with the frozen field's current."""
    eta = np.concatenate([[0.0], np.cumsum(seg)])
    return waypoint_route(points, eta, grid.speed, lambda at, _: grid.spec.field.sample(at))


def waypoint_route(
    points: np.ndarray,
    eta: np.ndarray,
    speed: float,
    current: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> Route:
    """A route from waypoints and their ETAs from the leg start: zero-length moves dropped,
    collinear waypoints merged (every kept ETA is the waypoint's own), headings by eq. (1)
    with ``current(points, etas)`` where each segment starts (segments can be long)."""
    total = float(eta[-1])
    if total == 0.0:
        return Route(points[[0, -1]], np.array([0.0, 0.0]), np.full(2, np.nan), 0.0)
    nonzero = _dedupe(points)
    points, eta = points[nonzero], eta[nonzero]
    eta[-1] = total
    keep = _merge_collinear(points)
    points, eta = points[keep], eta[keep]
    heading = np.full(points.shape[0], np.nan)
    delta = points[1:] - points[:-1]
    unit = delta / np.hypot(delta[:, 0], delta[:, 1])[:, None]
    heading[:-1] = heading_of(current(points[:-1], eta[:-1]), unit, speed)
    return Route(points, eta, heading, total)


def straight_route(start: np.ndarray, end: np.ndarray, travel_time: float) -> Route:
    """A leg as one straight segment, for caller-given cost matrices (no field known).

    ETA is linear along the segment (only its ends are waypoints) and headings are NaN.
    """
    points = np.vstack([np.asarray(start, dtype=float), np.asarray(end, dtype=float)])
    travel_time = float(travel_time)
    return Route(points, np.array([0.0, travel_time]), np.full(2, np.nan), travel_time)
