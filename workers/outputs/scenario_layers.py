"""What a result carries beside its routes: compass headings, the scenario's obstacles and a
dataset's land as Polygon features, and which dataset slice was planned with.

These complete the FeatureCollection that `workers.outputs.geojson.feature_collection` built
and `workers.geo.frames.to_wgs84` moved onto the Earth, so they are computed in the result's
own frame: local metres for a local scenario without an origin, WGS 84 [lon, lat] otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from driftfleet.schemas.scenario import (
    DatasetField,
    GeoJSONObstacle,
    PolygonObstacle,
    RectangleObstacle,
    Scenario,
)
from driftfleet.workers.geo import frames
from driftfleet.workers.geo.currents import CurrentSlice
from driftfleet.workers.geo.datasets import DatasetStore

MAX_LAND_NODES = 100_000
"""Dataset nodes inside the region beyond which land is not outlined: the outline's cost grows
with the nodes (one box per run of land along a row, then their union; measured 1.0 s at this
limit, 316 x 316 nodes of a ragged coast with scattered one-node specks)."""
COORDINATE_DIGITS = 8
"""Decimals of an outline's coordinates, as for routes (about a millimetre in degrees)."""


def compass_degrees(heading: list[float | None]) -> list[float | None]:
    """Headings in radians counter-clockwise from east as compass degrees clockwise from
    north, in [0, 360); None stays None (a route's last waypoint)."""
    out: list[float | None] = []
    for h in heading:
        if h is None:
            out.append(None)
            continue
        out.append(round((90.0 - math.degrees(h)) % 360.0, 6) % 360.0)
    return out


def _closed_ccw(ring: list[list[float]], exterior: bool) -> list[list[float]]:
    """A closed ring wound as RFC 7946 asks: exterior counter-clockwise, holes clockwise."""
    xy = [list(map(float, p[:2])) for p in ring]
    if xy[0] == xy[-1]:
        xy = xy[:-1]
    area = 0.5 * sum(
        xy[i][0] * xy[(i + 1) % len(xy)][1] - xy[(i + 1) % len(xy)][0] * xy[i][1]
        for i in range(len(xy))
    )
    if (area > 0) != exterior:
        xy = xy[::-1]
    return [*xy, xy[0]]


def _polygons(obstacle: RectangleObstacle | PolygonObstacle | GeoJSONObstacle) -> list[Any]:
    """An obstacle as a list of polygons, each a list of rings (exterior first)."""
    if isinstance(obstacle, RectangleObstacle):
        (x0, x1), (y0, y1) = obstacle.x, obstacle.y
        return [[[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]]]
    if isinstance(obstacle, PolygonObstacle):
        return [[[list(p) for p in obstacle.vertices]]]
    geometry = obstacle.geometry.model_dump(mode="json")
    if geometry["type"] == "Polygon":
        return [geometry["coordinates"]]
    return list(geometry["coordinates"])


def _geometry(polygons: list[Any], convert: Any) -> dict[str, Any]:
    shaped = [
        [
            _closed_ccw(
                np.round(convert(np.asarray(ring, dtype=float)), COORDINATE_DIGITS).tolist(),
                k == 0,
            )
            for k, ring in enumerate(rings)
        ]
        for rings in polygons
    ]
    if len(shaped) == 1:
        return {"type": "Polygon", "coordinates": shaped[0]}
    return {"type": "MultiPolygon", "coordinates": shaped}


def _converter(scenario: Scenario) -> Any:
    """Scenario coordinates -> the result's: lon/lat for a local frame with an origin."""
    frame = scenario.frame
    if frame is None or scenario.crs == "EPSG:4326":
        return lambda xy: np.asarray(xy, dtype=float).reshape(-1, 2)

    def to_lonlat(xy: np.ndarray) -> np.ndarray:
        # Projected edges curve on the Earth only at the scale of the whole region: densify
        # long edges so that the outline follows the obstacle the planner avoided.
        return frame.to_lonlat(_densified(np.asarray(xy, dtype=float).reshape(-1, 2)))

    return to_lonlat


def _densified(ring: np.ndarray, step_m: float = 1000.0) -> np.ndarray:
    out: list[np.ndarray] = []
    for a, b in zip(ring, np.roll(ring, -1, axis=0), strict=True):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step_m))
        out.extend(a + (b - a) * t for t in np.arange(n) / n)
    return np.asarray(out)


def obstacle_features(scenario: Scenario) -> list[dict[str, Any]]:
    """One Polygon (or MultiPolygon) Feature per scenario obstacle, ``"role": "obstacle"``."""
    convert = _converter(scenario)
    return [
        {
            "type": "Feature",
            "id": f"obstacle-{i}",
            "geometry": _geometry(_polygons(o), convert),
            "properties": {"role": "obstacle", "obstacle": i, "kind": o.kind, "source": "scenario"},
        }
        for i, o in enumerate(scenario.obstacles)
    ]


def _region_lonlat(scenario: Scenario) -> tuple[float, float, float, float]:
    r = scenario.region
    if scenario.crs == "EPSG:4326" or scenario.frame is None:
        return r.x_min, r.y_min, r.x_max, r.y_max
    corners = [[r.x_min, r.y_min], [r.x_max, r.y_min], [r.x_max, r.y_max], [r.x_min, r.y_max]]
    outline = scenario.frame.to_lonlat(_densified(np.array(corners, dtype=float)))
    lo, hi = outline.min(axis=0), outline.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def land_feature(scenario: Scenario, data: CurrentSlice) -> dict[str, Any] | None:
    """The dataset's land (nodes without a current) inside the region as one (Multi)Polygon
    Feature in lon/lat, ``"role": "obstacle"``, ``"source": "dataset"``; each node stands for
    the cell around it, halfway to its neighbours. None without land in the region."""
    import shapely
    from shapely.geometry import box

    lon0, lat0, lon1, lat1 = _region_lonlat(scenario)
    i = np.flatnonzero((data.lon >= lon0) & (data.lon <= lon1))
    j = np.flatnonzero((data.lat >= lat0) & (data.lat <= lat1))
    # One node more on each side: land just outside the region still reaches into it.
    i = np.arange(max(0, i.min() - 1), min(data.lon.size, i.max() + 2)) if i.size else i
    j = np.arange(max(0, j.min() - 1), min(data.lat.size, j.max() + 2)) if j.size else j
    if i.size == 0 or j.size == 0 or i.size * j.size > MAX_LAND_NODES:
        return None
    land = np.isnan(data.u[np.ix_(j, i)]) | np.isnan(data.v[np.ix_(j, i)])
    if not land.any():
        return None
    edges_x = np.concatenate(
        [[data.lon[i[0]]], 0.5 * (data.lon[i[:-1]] + data.lon[i[1:]]), [data.lon[i[-1]]]]
    )
    edges_y = np.concatenate(
        [[data.lat[j[0]]], 0.5 * (data.lat[j[:-1]] + data.lat[j[1:]]), [data.lat[j[-1]]]]
    )
    # One box per run of land along a row: far fewer shapes to union than cells.
    cells = []
    for b, row in enumerate(land):
        flips = np.flatnonzero(np.diff(np.concatenate([[0], row.astype(np.int8), [0]])))
        for start, stop in zip(flips[::2], flips[1::2], strict=True):
            cells.append(box(edges_x[start], edges_y[b], edges_x[stop], edges_y[b + 1]))
    shape = shapely.union_all(cells).intersection(box(lon0, lat0, lon1, lat1))
    if shape.is_empty or shape.area == 0.0:
        return None
    parts = [shape] if shape.geom_type == "Polygon" else list(getattr(shape, "geoms", []))
    polygons = [g for g in parts if g.geom_type == "Polygon" and g.area > 0]
    rings = [
        [list(map(list, p.exterior.coords)), *[list(map(list, h.coords)) for h in p.interiors]]
        for p in polygons
    ]
    return {
        "type": "Feature",
        "id": "land",
        "geometry": _geometry(rings, lambda xy: np.asarray(xy, dtype=float).reshape(-1, 2)),
        "properties": {"role": "obstacle", "kind": "land", "source": "dataset"},
    }


def complete(
    collection: dict[str, Any], scenario: Scenario, datasets: DatasetStore | None = None
) -> dict[str, Any]:
    """Add ``heading_deg`` to every route, the obstacles (and a dataset's land) as features,
    and ``summary.dataset`` (the slice used) for a dataset field; returns ``collection``."""
    for feature in collection["features"]:
        props = feature["properties"]
        if props.get("role") == "route" and "heading" in props:
            props["heading_deg"] = compass_degrees(props["heading"])
    collection["features"].extend(obstacle_features(scenario))
    field = scenario.field
    if isinstance(field, DatasetField) and scenario.cost_matrix is None:
        data = frames.dataset_slice(scenario, datasets)
        if data is not None:
            collection["summary"]["dataset"] = {
                "id": field.id,
                "requested_time": field.time,
                "requested_depth": field.depth,
                "land": field.land,
                **data.selected,
            }
            if field.land == "obstacle":
                land = land_feature(scenario, data)
                if land is not None:
                    collection["features"].append(land)
    return collection
