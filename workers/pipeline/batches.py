"""What one batch of fields plans, wherever it runs: in the job itself or in a fan-out
helper job on another worker (`runtime.jobs.plan_batches`). Pure planning plus the cache
store it leaves its outputs in: matrix lines (a target's column, a vehicle's row), the
fields themselves for jobs that keep them, or route legs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, Required, TypedDict

import numpy as np
from driftfleet.workers import planning
from driftfleet.workers.pipeline import cache

Direction = Literal["to", "from", "time"]
"""``"to"``: a target's time-to-go field and its matrix *column* (the times from the sources
to it); ``"from"`` (any-angle planner): a vehicle start's forward field and its matrix *row*
(the times from it to every target). Moving a vehicle then costs one forward search, where
columns measured from the vehicles would need every target's field again. ``"time"`` (a
time-varying current): a forward search in time from the point setting off at the item's
``depart``, and its line to the task's ``timed_points`` (`pipeline.time_plan`)."""


class Item(TypedDict, total=False):
    """One field of a batch, JSON-able: its point and field key, its direction (the task's
    when absent), and, when the legs from those starts (to those ends) are wanted instead of
    matrix lines, ``starts`` ("to") or ``ends`` ("from") with ``legs``, their store keys. A
    line in time (direction ``"time"``): searched setting off at ``depart``, its legs flown
    at each of ``retimes``."""

    point: Required[list[float]]
    key: Required[str]
    direction: Direction
    starts: list[list[float]]
    ends: list[list[float]]
    legs: list[str]
    depart: float
    retimes: list[float]


def plan_fields(
    graph: planning.Planner, points: np.ndarray, direction: Direction = "to"
) -> planning.TargetFields:
    """Time-to-go fields of ``points`` (``"to"``) or forward fields from them (``"from"``)."""
    if direction == "to":
        return planning.target_fields(graph, points)
    assert isinstance(graph, planning.AnyAngleGrid)
    return planning.origin_fields(graph, points)


def lines_of(
    graph: planning.Planner,
    fields: planning.TargetFields,
    others: np.ndarray,
    direction: Direction = "to",
) -> np.ndarray:
    """``(k, d)``: per field, its times from the ``d`` points ``others`` (a column, ``"to"``)
    or to them (a row, ``"from"``)."""
    if direction == "to":
        return planning.times_from(graph, fields, others).T
    assert isinstance(graph, planning.AnyAngleGrid)
    return planning.times_to(graph, fields, others)


def plan_lines(
    graph: planning.Planner,
    points: np.ndarray,
    keys: Sequence[str],
    others: np.ndarray,
    keep_fields: bool,
    store: cache.Store,
    direction: Direction = "to",
) -> tuple[planning.TargetFields, np.ndarray, int]:
    """Plan the fields of ``points`` and their matrix lines at ``others`` (see `lines_of`);
    offer the lines (and the fields when ``keep_fields``) to the store. Returns the fields,
    the ``(k, len(others))`` lines and the bytes offered (the store may evict or refuse)."""
    fields = plan_fields(graph, points, direction)
    lines = lines_of(graph, fields, others, direction)
    digest = cache.sources_digest(others)
    items = {
        cache.column_key(key, digest): cache.encode_arrays({"times": lines[i]})
        for i, key in enumerate(keys)
    }
    if keep_fields:
        items.update(
            {
                key: cache.encode_arrays({"times": fields.times[i], "next_hop": fields.next_hop[i]})
                for i, key in enumerate(keys)
            }
        )
    store.set_many(items)
    return fields, lines, sum(len(v) for v in items.values())


def plan_items(
    graph: planning.Planner, gkey: str, items: list[Item], task: dict[str, Any], store: cache.Store
) -> tuple[planning.TargetFields, list[np.ndarray] | None, dict[str, planning.Route], int]:
    """Plan the fields of a batch and leave in the store what ``task`` asks for: with
    ``task["sources"]`` / ``task["targets"]`` the matrix lines of the "to" / "from" items at
    those points (and the fields when ``task["keep_fields"]``), otherwise every item's legs
    from its ``"starts"`` ("to") or to its ``"ends"`` ("from"). An item's direction is its
    ``"direction"``, else the task's, else "to", so one batch may mix both. Returns the
    fields and the lines (or None) in item order, the legs by key and the bytes offered."""
    default: Direction = task.get("direction", "to")
    order: dict[Direction, list[int]] = {}
    for i, item in enumerate(items):
        order.setdefault(item.get("direction", default), []).append(i)
    if "time" in order:
        return _timed_items(graph, [items[i] for i in order["time"]], task, store)
    k = len(items)
    times = np.empty((k, 0))
    hops = np.empty((k, 0), dtype=np.int32)
    points = np.asarray([item["point"] for item in items], dtype=float).reshape(-1, 2)
    lines: list[np.ndarray] | None = [np.empty(0)] * k
    legs: dict[str, planning.Route] = {}
    size = 0
    for direction, idx in order.items():
        keys = [items[i]["key"] for i in idx]
        others = task.get("sources" if direction == "to" else "targets")
        if others is not None:
            at = np.asarray(others, dtype=float).reshape(-1, 2)
            fields, got, part = plan_lines(
                graph, points[idx], keys, at, bool(task["keep_fields"]), store, direction
            )
            assert lines is not None
            for r, i in enumerate(idx):
                lines[i] = got[r]
        else:
            lines = None
            fields = plan_fields(graph, points[idx], direction)
            mine = _item_legs(graph, gkey, [items[i] for i in idx], fields, direction)
            encoded = {key: cache.encode_route(leg) for key, leg in mine.items()}
            store.set_many(encoded)
            legs.update(mine)
            part = sum(len(v) for v in encoded.values())
        size += part
        if len(order) == 1:  # one direction, in item order: the fields as planned, no copy
            return planning.TargetFields(fields.times, fields.next_hop, points), lines, legs, size
        if times.shape[1] == 0:
            times = np.empty((k, fields.times.shape[1]))
            hops = np.empty((k, fields.times.shape[1]), dtype=np.int32)
        times[idx] = fields.times
        hops[idx] = fields.next_hop
    return planning.TargetFields(times, hops, points), lines, legs, size


def _item_legs(
    graph: planning.Planner,
    gkey: str,
    items: list[Item],
    fields: planning.TargetFields,
    direction: Direction,
) -> dict[str, planning.Route]:
    if direction == "to":
        return {
            cache.leg_key(gkey, start, fields.points[i]): planning.route(
                graph, fields, i, np.asarray(start)
            )
            for i, item in enumerate(items)
            for start in item["starts"]
        }
    assert isinstance(graph, planning.AnyAngleGrid)
    return {
        cache.out_leg_key(gkey, fields.points[i], end): planning.route_from(
            graph, fields, i, np.asarray(end)
        )
        for i, item in enumerate(items)
        for end in item["ends"]
    }


def _timed_items(
    graph: planning.Planner, items: list[Item], task: dict[str, Any], store: cache.Store
) -> tuple[planning.TargetFields, list[np.ndarray] | None, dict[str, planning.Route], int]:
    """Lines in time (a batch of ``"time"`` items only): each item's source searched at its
    ``depart``, its legs to the task's ``timed_points`` flown at each of its ``retimes``,
    stored under the item's key."""
    from driftfleet.workers.planning.time_search import retimed_lines

    points = np.asarray([item["point"] for item in items], dtype=float).reshape(-1, 2)
    departs = np.asarray([float(item["depart"]) for item in items])
    dest = np.asarray(task["timed_points"], dtype=float).reshape(-1, 2)
    lines = retimed_lines(graph, points, departs, [item["retimes"] for item in items], dest)
    encoded = {
        item["key"]: cache.encode_arrays({"times": lines[i]}) for i, item in enumerate(items)
    }
    store.set_many(encoded)
    empty = planning.TargetFields(np.empty((0, 0)), np.empty((0, 0), dtype=np.int32), points)
    return empty, list(lines), {}, sum(len(v) for v in encoded.values())
