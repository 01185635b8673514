"""What a map of a job shows, as plain JSON-able layers: one source for both pictures.

The HTML map (`service/routes/maps.py` + `service/static/map.js`) and the matplotlib plot
(`driftfleet/plot.py`) draw exactly these layers, so the two cannot show different things:
the current field sampled on a coarse lattice, obstacles as polygon rings, every route with
its colour and the ETA at each target it visits, the targets with their demands, and the
legend's figures (objective, bound, q).

The frame is the result's: ``summary.crs`` ``"EPSG:4326"`` means longitude/latitude degrees,
absent or ``"local"`` means the scenario's local metres. Routes and targets are read from the
result (already in that frame), obstacles and the field from the scenario, moved onto the
Earth when a local scenario with an ``origin`` has a geographic result.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from driftfleet.schemas.scenario import PlanningInputs
from driftfleet.workers.geo import world
from pydantic import ValidationError

GEOGRAPHIC = "EPSG:4326"
WGS84_A, WGS84_E2 = 6_378_137.0, 6.69437999014e-3
"""WGS 84 semi-major axis (m) and first eccentricity squared."""
FIELD_LATTICE = 21
"""Arrows along the longer side of the region: coarse enough to read each arrow."""
PALETTE = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#9467bd",
    "#ff7f0e",
    "#17becf",
    "#e377c2",
    "#8c564b",
    "#bcbd22",
    "#393b79",
    "#ad494a",
    "#637939",
    "#7b4173",
    "#3182bd",
    "#e6550d",
    "#31a354",
    "#756bb1",
    "#636363",
    "#843c39",
    "#8c6d31",
)
"""Route colours, one per vehicle in scenario order (matplotlib's tab10 then darker tones);
chosen apart from the field's viridis scale and the grey of the obstacles."""
PADDING = 0.03
"""Margin around the drawn extent, as a fraction of its size."""


def vehicle_colour(index: int) -> str:
    """The colour of the ``index``-th vehicle (cycling through `PALETTE`)."""
    return PALETTE[index % len(PALETTE)]


def _rings(obstacle: dict[str, Any]) -> list[list[list[float]]]:
    """An obstacle's outline as closed rings (the first is the outside, then holes)."""
    kind = obstacle.get("kind")
    if kind == "rectangle":
        (x0, x1), (y0, y1) = obstacle["x"], obstacle["y"]
        return [[[x0, y0], [x1, y0], [x1, y1], [x0, y1]]]
    if kind == "polygon":
        return [[list(map(float, p)) for p in obstacle["vertices"]]]
    if kind == "geojson":  # a GeoJSON Polygon or MultiPolygon, holes allowed
        geometry = obstacle["geometry"]
        polygons = (
            [geometry["coordinates"]] if geometry["type"] == "Polygon" else geometry["coordinates"]
        )
        return [[list(map(float, p[:2])) for p in ring] for poly in polygons for ring in poly]
    return []


def _oriented(rings: list[list[list[float]]]) -> list[list[list[float]]]:
    """The outside counter-clockwise, holes clockwise: then a nonzero-winding fill
    (matplotlib's) leaves the holes open, as an even-odd one (the SVG's) does."""
    out = []
    for k, ring in enumerate(rings):
        xy = np.asarray(ring, dtype=float)
        area = 0.5 * float(
            np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
        )
        out.append(ring if (area > 0) == (k == 0) else ring[::-1])
    return out


Frame = Callable[[np.ndarray], np.ndarray]
"""Scenario coordinates (k, 2) -> the map's coordinates (k, 2)."""


def tangent_plane(origin: Sequence[float]) -> Frame:
    """Local metres east/north of ``origin`` [lon, lat] -> lon/lat degrees, on the plane
    tangent to the WGS 84 ellipsoid there (its radii of curvature at the origin).

    Any local projection centred on the origin with x east and y north agrees with this to
    first order: the difference grows as (distance / Earth radius)^2, about 3 cm at 10 km.
    """
    lon0, lat0 = float(origin[0]), float(origin[1])
    s2 = math.sin(math.radians(lat0)) ** 2
    meridian = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    normal = WGS84_A / math.sqrt(1 - WGS84_E2 * s2)
    per_east = math.degrees(1 / (normal * math.cos(math.radians(lat0))))
    per_north = math.degrees(1 / meridian)

    def convert_(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.column_stack([lon0 + xy[:, 0] * per_east, lat0 + xy[:, 1] * per_north])

    return convert_


def _frame(scenario: dict[str, Any], geographic: bool) -> Frame | None:
    """How the scenario's coordinates reach the map's frame, or None if they cannot."""
    if not geographic or scenario.get("crs") == GEOGRAPHIC:
        return lambda xy: np.asarray(xy, dtype=float).reshape(-1, 2)
    # A geographic result of a local scenario: its frame is placed on the Earth by "origin".
    origin = scenario.get("origin")
    return tangent_plane(origin) if origin is not None else None


def _obstacles(scenario: dict[str, Any], frame: Frame) -> list[list[list[list[float]]]]:
    return [
        _oriented([frame(np.asarray(ring)).tolist() for ring in rings])
        for o in scenario.get("obstacles") or []
        if (rings := _rings(o))
    ]


def _field_lattice(scenario: dict[str, Any], frame: Frame) -> dict[str, Any] | None:
    """The current at the nodes of a coarse lattice over the region, or None if not drawable.

    In a lon/lat scenario only a uniform current is unambiguous here; fields defined in the
    planner's projected metres (or read from a dataset) are left out rather than misdrawn.
    """
    data = scenario.get("field")
    if not data or scenario.get("cost_matrix") is not None:
        return None
    if scenario.get("crs") == GEOGRAPHIC and data.get("kind") != "uniform":
        return None
    r = scenario["region"]
    try:
        inputs = PlanningInputs.model_validate(
            {"region": r, "grid": scenario.get("grid", {}), "field": data}
        )
    except ValidationError:  # a kind this module does not know (e.g. a newer dataset field)
        return None
    field = world.planning_spec(inputs).field
    width, height = r["x_max"] - r["x_min"], r["y_max"] - r["y_min"]
    step = max(width, height) / FIELD_LATTICE
    nx, ny = max(2, round(width / step)), max(2, round(height / step))
    # Cell centres of an nx x ny lattice: arrows never sit on the frame.
    xs = r["x_min"] + (np.arange(nx) + 0.5) * width / nx
    ys = r["y_min"] + (np.arange(ny) + 0.5) * height / ny
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    current = field.sample(grid)
    grid = frame(grid)
    speed = np.hypot(current[:, 0], current[:, 1])
    top = float(speed.max())
    # One speed everywhere (a uniform current): scale the colours from calm water up to it.
    bottom = float(speed.min()) if top - float(speed.min()) > 1e-9 * max(top, 1.0) else 0.0
    return {
        "points": grid.round(6).tolist(),
        "u": current[:, 0].round(6).tolist(),
        "v": current[:, 1].round(6).tolist(),
        "speed_min": bottom,
        "speed_max": top,
        # Affine frames keep the lattice regular: its steps in the map's units.
        "spacing": [float(grid[1, 0] - grid[0, 0]), float(grid[nx, 1] - grid[0, 1])],
    }


def _stops(properties: dict[str, Any]) -> list[dict[str, Any]]:
    """Each visited target with its ETA: leg k ends at the k-th target of the route."""
    etas = np.cumsum(properties.get("leg_times") or [])
    return [
        {"target": t, "eta": float(eta)}
        for t, eta in zip(properties["targets"], etas, strict=False)
    ]


def _extent(
    points: list[list[float]], scenario: dict[str, Any], frame: Frame | None, geographic: bool
) -> list[float]:
    """[x_min, y_min, x_max, y_max] of the region (when planned) and everything drawn."""
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    if scenario.get("cost_matrix") is None and "region" in scenario and frame is not None:
        r = scenario["region"]
        xy = np.vstack([xy, frame(np.array([[r["x_min"], r["y_min"]], [r["x_max"], r["y_max"]]]))])
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    # A single point (or a straight line) still needs an area to draw in.
    floor = 1e-3 if geographic else 1.0
    pad = np.maximum((hi - lo) * PADDING, floor)
    return [*(lo - pad).tolist(), *(hi + pad).tolist()]


def map_layers(scenario: dict[str, Any], result: dict[str, Any]) -> dict[str, Any]:
    """The layers of a job's map from its scenario (wire dict) and result FeatureCollection."""
    summary = result.get("summary", {})
    crs = summary.get("crs") or "local"
    geographic = crs == GEOGRAPHIC
    colours = {v["id"]: vehicle_colour(k) for k, v in enumerate(scenario.get("vehicles", []))}
    routes: list[dict[str, Any]] = []
    targets: list[dict[str, Any]] = []
    drawn: list[list[float]] = []
    for feature in result.get("features", []):
        p, geometry = feature["properties"], feature["geometry"]
        coords = geometry["coordinates"]
        if p.get("role") in ("route", "idle_vehicle"):
            line = coords if geometry["type"] == "LineString" else [coords]
            line = [list(map(float, c[:2])) for c in line]
            drawn.extend(line)
            routes.append(
                {
                    "vehicle": p["vehicle"],
                    "capability": p["capability"],
                    "speed": p.get("speed"),
                    "colour": colours.get(p["vehicle"], vehicle_colour(len(colours))),
                    "coordinates": line,
                    "travel_time": float(p.get("travel_time", 0.0)),
                    "stops": _stops(p),
                }
            )
        elif p.get("role") == "target":
            position = list(map(float, coords[:2]))
            drawn.append(position)
            targets.append(
                {
                    "id": p["target"],
                    "position": position,
                    "demands": list(p.get("demands", [])),
                    "visited_by": dict(p.get("visited_by", {})),
                }
            )
    frame = _frame(scenario, geographic)
    mid_lat = 0.0
    extent = _extent(drawn, scenario, frame, geographic)
    if geographic:
        mid_lat = 0.5 * (extent[1] + extent[3])
    return {
        "name": scenario.get("name"),
        "crs": crs,
        "axes": (
            ["longitude (°E)", "latitude (°N)"] if geographic else ["x east (m)", "y north (m)"]
        ),
        # Degrees of longitude shrink with latitude: the renderers stretch y by this factor so
        # that a metre is as long east as north (an equirectangular view, no tiles needed).
        "aspect": 1.0 / math.cos(math.radians(mid_lat)) if geographic else 1.0,
        "extent": extent,
        "field": _field_lattice(scenario, frame) if frame else None,
        "obstacles": _obstacles(scenario, frame) if frame else [],
        "routes": routes,
        "targets": targets,
        "legend": {
            k: summary.get(k)
            for k in (
                "algorithm",
                "seed",
                "objective",
                "lower_bound",
                "q",
                "paper_lower_bound",
                "paper_q",
            )
        },
    }
