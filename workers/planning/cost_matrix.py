"""The contract's travel-time matrix: nodes are the targets, then the vehicles."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning.anyangle import AnyAngleGrid
from driftfleet.workers.planning.grid import PlanningSpec, check_positions
from driftfleet.workers.planning.planner import (
    Planner,
    build_planner,
    origin_fields,
    target_fields,
    times_from,
    times_to,
)
from driftfleet.workers.planning.routes import Route, route, route_from
from driftfleet.workers.planning.time_to_go import TargetFields


@dataclass(frozen=True, eq=False)
class CostMatrix:
    """Travel times for every speed profile.

    Attributes
    ----------
    speeds : tuple of float
        Distinct vehicle speeds, sorted.
    profiles : ndarray of int, shape (m,)
        Index into ``speeds`` of each vehicle.
    times : ndarray, shape (P, n + m, n)
        ``times[p, i, j]``: time (s) from node ``i`` (targets ``0..n-1``, then vehicles) to
        target ``j`` for a vehicle of speed ``speeds[p]``; ``inf`` when unreachable. With the
        any-angle planner a vehicle's row is planned at its own speed only (its forward
        field) and is ``inf`` in the other profiles, where it never travels.
    graphs : tuple of Planner
        One per profile (a ``StencilGraph`` or an ``AnyAngleGrid``, per ``spec.planner``).
    fields : tuple of TargetFields
        One per profile, reusable for re-plans and ``route``.
    origins : tuple of TargetFields or None
        Any-angle: per profile, the forward fields of its vehicles (in vehicle order, see
        ``origin_vehicles``) for ``route_from``; None for the stencil planner.
    """

    speeds: tuple[float, ...]
    profiles: np.ndarray
    times: np.ndarray
    graphs: tuple[Planner, ...]
    fields: tuple[TargetFields, ...]
    origins: tuple[TargetFields | None, ...] = ()

    nodes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def origin_vehicles(self, p: int) -> np.ndarray:
        """The vehicles of profile ``p``, in the order of ``origins[p]``."""
        return np.flatnonzero(self.profiles == p)

    def leg(self, p: int, i: int, j: int) -> Route:
        """The route ``times[p, i, j]`` timed: from node ``i`` to target ``j`` at speed
        ``speeds[p]`` (on the target's field, or the vehicle's forward field)."""
        n = self.times.shape[2]
        graph, origins = self.graphs[p], self.origins[p] if self.origins else None
        if i < n or origins is None:
            return route(graph, self.fields[p], j, self.nodes[i])
        assert isinstance(graph, AnyAngleGrid)
        local = int(np.searchsorted(self.origin_vehicles(p), i - n))
        return route_from(graph, origins, local, self.fields[p].points[j])

    def vehicle_rows(self) -> np.ndarray:
        """``(m, n)``: time from each vehicle's start to each target at its own speed."""
        n = self.times.shape[2]
        m = self.profiles.shape[0]
        return self.times[self.profiles, n + np.arange(m)]


def cost_matrix(
    spec: PlanningSpec,
    target_points: np.ndarray,
    vehicle_points: np.ndarray,
    vehicle_speeds: Sequence[float] | np.ndarray,
    progress: Callable[[float], None] | None = None,
    target_ids: Sequence[str] | None = None,
    vehicle_ids: Sequence[str] | None = None,
    threads: int | None = None,
) -> CostMatrix:
    """Build one planner per distinct speed and the ``(n + m, n)`` matrix for each.

    Parameters
    ----------
    spec : PlanningSpec
    target_points : ndarray, shape (n, 2)
    vehicle_points : ndarray, shape (m, 2)
    vehicle_speeds : sequence of float, length m
    progress : callable, optional
        Called with fractions in ``[0, 1]`` (``1.0`` last).
    target_ids, vehicle_ids : sequence of str, optional
        Names for error messages (default: indices).
    threads : int, optional
        Threads the any-angle searches and leg refinements run on (default
        `parallel.get_threads`); the result is the same bit for bit on any count.

    Raises
    ------
    PlanningError
        For a position outside the region or in an obstacle (path ``("targets"|"vehicles",
        i, "position")``), or a non-positive speed (path ``("vehicles", i, "speed")``).
    """
    targets = np.asarray(target_points, dtype=float).reshape(-1, 2)
    vehicles = np.asarray(vehicle_points, dtype=float).reshape(-1, 2)
    speeds_in = np.asarray(vehicle_speeds, dtype=float).reshape(-1)
    n, m = targets.shape[0], vehicles.shape[0]
    if speeds_in.shape[0] != m:
        raise PlanningError("one speed per vehicle is needed", ("vehicles",))
    for i in np.flatnonzero(~(np.isfinite(speeds_in) & (speeds_in > 0)))[:1]:
        name = vehicle_ids[i] if vehicle_ids is not None else str(i)
        raise PlanningError(
            f"vehicle {name!r} has speed {speeds_in[i]}; it must be positive",
            ("vehicles", int(i), "speed"),
        )
    target_ids = list(target_ids) if target_ids is not None else [str(i) for i in range(n)]
    vehicle_ids = list(vehicle_ids) if vehicle_ids is not None else [str(i) for i in range(m)]
    speeds = tuple(sorted({float(s) for s in speeds_in}))
    profiles = np.searchsorted(np.asarray(speeds), speeds_in).astype(np.intp)
    nodes = np.vstack([targets, vehicles])
    times = np.empty((len(speeds), n + m, n))
    graphs, fields = [], []
    origins: list[TargetFields | None] = []
    steps = 2 * len(speeds)
    for p, speed in enumerate(speeds):
        graph = build_planner(spec, speed)
        if p == 0:
            check_positions(spec, targets, target_ids, "targets", grid=graph.grid)
            check_positions(spec, vehicles, vehicle_ids, "vehicles", grid=graph.grid)
        if progress is not None:
            progress((2 * p + 1) / (steps + 1))
        fld = target_fields(graph, targets, threads)
        if isinstance(graph, AnyAngleGrid):
            # Columns from the targets, rows out of this speed's vehicles' starts.
            times[p] = np.inf
            times[p, :n] = times_from(graph, fld, targets, threads)
            mine = np.flatnonzero(profiles == p)
            out = origin_fields(graph, vehicles[mine], threads)
            times[p, n + mine] = times_to(graph, out, targets, threads)
            origins.append(out)
        else:
            times[p] = times_from(graph, fld, nodes)
            origins.append(None)
        graphs.append(graph)
        fields.append(fld)
        if progress is not None:
            progress((2 * p + 2) / (steps + 1))
    # Exact zeros on the diagonal, whatever the joins did in floating point.
    times[:, np.arange(n), np.arange(n)] = 0.0
    times.setflags(write=False)
    if progress is not None:
        progress(1.0)
    return CostMatrix(speeds, profiles, times, tuple(graphs), tuple(fields), tuple(origins), nodes)
