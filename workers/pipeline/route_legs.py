"""Each vehicle's legs as planned polylines: cached legs as they are, the others walked on
their target's (or, for a route's first any-angle leg, the vehicle's forward) field, which a
streaming job plans again here, fanned out when the context can; straight segments for a
caller-given matrix."""

from __future__ import annotations

from typing import Any

import numpy as np
from driftfleet.workers import assignment, planning
from driftfleet.workers.mission import Mission
from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import Direction, Item, plan_items
from driftfleet.workers.pipeline.context import Context, Fanout, PlanStats
from driftfleet.workers.pipeline.end_legs import EndLegs, end_leg
from driftfleet.workers.pipeline.matrix import REPLAN_CHUNK, SpeedPlan


def route_legs(
    mission: Mission,
    solution: assignment.Solution,
    times: np.ndarray,
    planned: list[SpeedPlan],
    stats: PlanStats,
    ctx: Context | None = None,
    ends: EndLegs | None = None,
) -> list[list[planning.Route]]:
    """Each vehicle's legs as planned polylines (straight segments for a given cost matrix),
    the final leg to its recovery point included when it has one and a route.

    Cached legs are taken as they are; the others are walked on their target's field, which
    a streaming job plans again here, once per (speed, target) among the legs it still needs.
    """
    legs = _target_legs(mission, solution, times, planned, stats, ctx)
    if ends is None:
        return legs
    profiles, targets = mission.profiles, mission.targets
    for k, route in enumerate(solution.routes):
        if not route or ends.index[k] < 0:
            continue
        here = targets[route[-1]]
        if planned:
            p = int(profiles[k])
            legs[k].append(end_leg(planned[p], ends, p, int(ends.index[k]), here))
        else:
            home = mission.end_of(k)
            assert home is not None
            legs[k].append(planning.straight_route(here, home, ends.times[k, route[-1]]))
    return legs


def _target_legs(
    mission: Mission,
    solution: assignment.Solution,
    times: np.ndarray,
    planned: list[SpeedPlan],
    stats: PlanStats,
    ctx: Context | None,
) -> list[list[planning.Route]]:
    """The legs into the targets of every route (see `route_legs`): a route's first leg on
    its vehicle's forward field (any-angle), the others on their target's field."""
    profiles, targets, vehicles = mission.profiles, mission.targets, mission.vehicles
    n = len(targets)
    wanted: list[list[tuple[int, np.ndarray, int]]] = []  # per vehicle: (profile, start, j)
    for k, route in enumerate(solution.routes):
        here = [vehicles[k]] + [targets[j] for j in route]
        wanted.append([(int(profiles[k]), here[i], j) for i, j in enumerate(route)])
    if not planned:
        return [
            [
                planning.straight_route(
                    start, targets[j], times[p, n + k if i == 0 else solution.routes[k][i - 1], j]
                )
                for i, (p, start, j) in enumerate(legs)
            ]
            for k, legs in enumerate(wanted)
        ]
    # (profile, direction, field index, start, j): "from" legs leave vehicle k's start, field
    # index = k's place among its profile's vehicles.
    flat: list[tuple[int, Direction, int, np.ndarray, int]] = []
    for k, legs in enumerate(wanted):
        for i, (p, start, j) in enumerate(legs):
            if i == 0 and planned[p].forward:
                flat.append((p, "from", int(np.searchsorted(planned[p].vehicles, k)), start, j))
            else:
                flat.append((p, "to", j, start, j))
    keys = [
        cache.out_leg_key(planned[p].gkey, start, targets[j])
        if d == "from"
        else cache.leg_key(planned[p].gkey, start, targets[j])
        for p, d, _, start, j in flat
    ]
    got: dict[str, planning.Route] = {}
    store = planned[0].store
    unique = list(dict.fromkeys(keys))
    for key, value in zip(unique, store.get_many(unique), strict=True):
        if value is not None:
            got[key] = cache.decode_route(value)
            stats.cache_bytes += len(value)
    # (profile, direction, field index) -> [(key, the leg's other end: start or target)]
    todo: dict[tuple[int, Direction, int], list[tuple[str, np.ndarray]]] = {}
    for key, (p, d, f, start, j) in zip(keys, flat, strict=True):
        if key not in got:
            todo.setdefault((p, d, f), []).append((key, start if d == "to" else targets[j]))
    fresh: dict[str, bytes] = {}
    # Last speed first: its graph is the one the process still holds.
    for p, plan_ in reversed(list(enumerate(planned))):
        directions: tuple[Direction, ...] = ("to", "from")
        wanted_fields = {d: sorted(f for q, e, f in todo if q == p and e == d) for d in directions}
        if not any(wanted_fields.values()):
            continue
        if ctx is not None and ctx.fanout is not None and not plan_.keep_fields:
            # A streaming job plans these fields again: share that over the workers too,
            # both directions in one round.
            _fan_out_legs(plan_, wanted_fields, todo, got, ctx.fanout)
            continue
        for d, fs in wanted_fields.items():
            for start_ in range(0, len(fs), REPLAN_CHUNK):
                part = fs[start_ : start_ + REPLAN_CHUNK]
                fields = plan_.field_of(part, d)
                graph = plan_.graph()
                for i, f in enumerate(part):
                    for key, other in todo[(p, d, f)]:
                        if d == "to":
                            got[key] = planning.route(graph, fields, i, other)
                        else:
                            assert isinstance(graph, planning.AnyAngleGrid)
                            got[key] = planning.route_from(graph, fields, i, other)
                        fresh[key] = cache.encode_route(got[key])
    store.set_many(fresh)
    stats.cache_bytes += sum(len(v) for v in fresh.values())
    out, it = [], iter(keys)
    for legs in wanted:
        out.append([got[next(it)] for _ in legs])
    return out


def _fan_out_legs(
    plan_: SpeedPlan,
    wanted: dict[Direction, list[int]],
    todo: dict[tuple[int, Direction, int], list[tuple[str, np.ndarray]]],
    got: dict[str, planning.Route],
    fanout: Fanout,
) -> None:
    """Plan the legs on the fields ``wanted`` (per direction, speed ``plan_.profile``)
    through the fan-out, in one round, into ``got``."""
    stats, store, p = plan_.stats, plan_.store, plan_.profile
    task: dict[str, Any] = {"keep_fields": False}

    def local(items: list[Item]) -> None:
        _, _, legs, size = plan_items(plan_.graph(), plan_.gkey, items, task, store)
        got.update(legs)
        stats.fields_replanned += len(items)
        stats.cache_bytes += size

    items: list[Item] = []
    for d, fs in wanted.items():
        points, keys, _ = plan_.of(d)
        for f in fs:
            # "legs": the item's output keys (twins at one point share a field key, not legs)
            item: Item = {
                "point": points[f].tolist(),
                "key": keys[f],
                "direction": d,
                "legs": [key for key, _ in todo[(p, d, f)]],
            }
            others = [other.tolist() for _, other in todo[(p, d, f)]]
            if d == "to":
                item["starts"] = others
            else:
                item["ends"] = others
            items.append(item)

    fanout.compute(
        plan_.inputs,
        plan_.speed,
        items,
        task,
        local,
        lambda batch: [key for i in batch for key in i["legs"]],
    )
    for item in items:
        missing = [key for key in item["legs"] if key not in got]
        found = {k: v for k, v in zip(missing, store.get_many(missing), strict=True) if v}
        if len(found) == len(missing):
            got.update({key: cache.decode_route(value) for key, value in found.items()})
            stats.fields_replanned += int(bool(missing))
            stats.cache_bytes += sum(len(value) for value in found.values())
        else:  # evicted or lost since another worker stored it
            local([item])
