"""The legs into the vehicles' recovery points: per distinct point and speed one time-to-go
field, whose column from the targets is cached like theirs, or the caller's ``<id>:end``
columns of a given matrix."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from driftfleet.workers import planning
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.mission import Mission
from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import plan_lines
from driftfleet.workers.pipeline.context import Context, PlanStats
from driftfleet.workers.pipeline.matrix import SpeedPlan


@dataclass
class EndLegs:
    """Times from every target to each vehicle's recovery point, ``(m, n)`` (0 for an open
    route), and per speed profile the recovery points and their field keys, for geometry."""

    times: np.ndarray
    index: np.ndarray  # (m,) vehicle k's recovery point among its profile's points, -1: none
    points: dict[int, tuple[np.ndarray, list[str]]]


def plan_ends(
    mission: Mission, ctx: Context, stats: PlanStats, planned: list[SpeedPlan]
) -> EndLegs:
    """The legs into the recovery points: per distinct point and speed one time-to-go field,
    whose column from the targets is cached like theirs (and the field with it, for the final
    leg's geometry), or the ``<vehicle id>:end`` columns of a given matrix.

    Raises
    ------
    PlanningError
        A recovery point in an obstacle, path ``("vehicles", k, "end")``.
    """
    n, m = mission.n, mission.m
    points, index = mission.ends, mission.end_index
    if mission.given_end_times is not None:
        return EndLegs(mission.given_end_times, index, {})
    times = np.zeros((m, n))
    by_profile: dict[int, tuple[np.ndarray, list[str]]] = {}
    if not len(points):
        return EndLegs(times, index, by_profile)
    started = time.perf_counter()
    spec = planned[0].spec
    owners = [int(np.flatnonzero(index == e)[0]) for e in range(len(points))]
    try:
        planning.check_positions(spec, points, [mission.vehicle_ids[k] for k in owners], "vehicles")
    except PlanningError as exc:
        e = int(exc.path[1]) if len(exc.path) > 1 else 0
        raise PlanningError(
            exc.message.replace("vehicle", "end point of vehicle", 1),
            ("vehicles", owners[e], "end"),
        ) from None
    profiles, targets = mission.profiles, mission.targets
    digest = cache.sources_digest(targets)
    local = np.full(m, -1, dtype=np.int64)
    for p in sorted({int(profiles[k]) for k in range(m) if index[k] >= 0}):
        plan_ = planned[p]
        mine = np.flatnonzero((profiles == p) & (index >= 0))
        used, local[mine] = np.unique(index[mine], return_inverse=True)  # this speed's points
        keys = [cache.field_key(plan_.gkey, q) for q in points[used]]
        cached = ctx.store.get_many([cache.column_key(k, digest) for k in keys])
        if all(v is not None for v in cached):
            into = np.stack([cache.decode_arrays(v)["times"] for v in cached if v], axis=1)
            stats.fields_reused += len(keys)
            stats.cache_bytes += sum(len(v) for v in cached if v)
        else:
            _, lines, size = plan_lines(plan_.graph(), points[used], keys, targets, True, ctx.store)
            into = lines.T
            stats.fields_computed += len(keys)
            stats.cache_bytes += size
        times[mine] = into[:, local[mine]].T  # into: (n, E_p)
        by_profile[p] = (points[used], keys)
    stats.seconds += time.perf_counter() - started  # part of the cost matrix's time
    return EndLegs(times, local, by_profile)


def end_leg(plan_: SpeedPlan, ends: EndLegs, p: int, e: int, start: np.ndarray) -> planning.Route:
    """The final leg from ``start`` into recovery point ``e`` of profile ``p``: on its field
    from the store, or planned again."""
    points, keys = ends.points[p]
    (value,) = plan_.store.get_many([keys[e]])
    if value is not None:
        a = cache.decode_arrays(value)
        fields = planning.TargetFields(
            times=a["times"][None], next_hop=a["next_hop"][None], points=points[[e]]
        )
    else:
        fields = planning.target_fields(plan_.graph(), points[[e]])
        plan_.stats.fields_replanned += 1
    return planning.route(plan_.graph(), fields, 0, start)
