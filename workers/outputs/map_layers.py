"""What a map of a job shows, as plain JSON-able layers: one source for both pictures.

The HTML map (`service/routes/maps.py` + `service/static/map.js`, on Leaflet) and the
matplotlib plot (`driftfleet/plot.py`) draw exactly these layers, so the two cannot show
different things: the current field sampled on a coarse lattice (a dataset field through the
job's dataset store, as the planner read it; a current that changes in time at several times,
`map_time`), obstacles and dataset land as polygon rings,
every route with its colour, its per-waypoint ETAs and the ETA at each target it visits, the
targets with their demands (skipped optional targets marked), and the legend's figures
(objective, bound, q).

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
from driftfleet.schemas.scenario import DatasetField, PlanningInputs
from driftfleet.workers.errors import MissionError
from driftfleet.workers.geo import frames, world
from driftfleet.workers.geo.datasets import DatasetStore
from driftfleet.workers.outputs import map_time
from driftfleet.workers.planning import TimeVaryingField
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
LAND_COLOUR = "#d9c89b"
"""Dataset land: a sand tone no route, arrow or obstacle uses (tests count its pixels)."""
OBSTACLE_COLOUR = "#8c8c8c"
SEA_COLOUR = "#f7fbff"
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


def _lattice(region: dict[str, Any]) -> tuple[np.ndarray, int, int]:
    """Cell centres of a coarse nx x ny lattice over ``region`` (arrows never sit on the
    frame), in the scenario's frame, and nx, ny."""
    r = region
    width, height = r["x_max"] - r["x_min"], r["y_max"] - r["y_min"]
    step = max(width, height) / FIELD_LATTICE
    nx, ny = max(2, round(width / step)), max(2, round(height / step))
    xs = r["x_min"] + (np.arange(nx) + 0.5) * width / nx
    ys = r["y_min"] + (np.arange(ny) + 0.5) * height / ny
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2), nx, ny


def _planning_inputs(scenario: dict[str, Any]) -> PlanningInputs | None:
    """What determines the field (None for a kind this module does not know)."""
    try:
        return PlanningInputs.model_validate(
            {
                k: scenario[k]
                for k in ("crs", "origin", "region", "grid", "field", "obstacles", "start_time")
                if scenario.get(k) is not None
            }
        )
    except ValidationError:
        return None


def _east_north(planning_frame: Any, lonlat: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Vectors in the planner's projected x/y axes at [lon, lat] points, as true east/north
    components (the projection turns directions by up to a few degrees at a region's edge)."""
    d = frames.ROTATION_STEP_DEG
    here = planning_frame.to_local(lonlat)
    east = planning_frame.to_local(lonlat + [d, 0.0]) - here  # noqa: RUF005 (numpy addition)
    north = planning_frame.to_local(lonlat + [0.0, d]) - here  # noqa: RUF005 (numpy addition)
    east /= np.linalg.norm(east, axis=1, keepdims=True)
    north /= np.linalg.norm(north, axis=1, keepdims=True)
    # uv = a * east + b * north, solved point by point.
    basis = np.stack([east, north], axis=-1)
    return np.linalg.solve(basis, uv[:, :, None])[:, :, 0]


def _field_samples(
    inputs: PlanningInputs,
    grid: np.ndarray,
    frame: Frame,
    datasets: DatasetStore | None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The current (east, north m/s; NaN on land) at ``grid`` points of the scenario's frame
    at each of the field's own times: ``(knots, values)``, ``values[k]`` of shape (points, 2)
    holding at ``knots[k]`` s after the mission start. A current that does not change has one
    knot, 0."""
    geographic = inputs.crs == GEOGRAPHIC
    data = inputs.field
    if isinstance(data, DatasetField):
        if inputs.frame is None:  # the schemas refuse this; nothing to place the file on
            return None
        try:
            series = frames.dataset_series(inputs, datasets)
            found = series.first if series is not None else frames.dataset_slice(inputs, datasets)
        except MissionError:  # the dataset expired since the job ran: draw the rest
            return None
        assert found is not None
        slices, seconds = (series.slices, series.seconds) if series else ((found,), (0.0,))
        # Datasets are east/north on lon/lat nodes: sample them where the map puts each point,
        # and leave out the points the planner calls land (nearest node without a value; the
        # first step holds the land of every step).
        lonlat = frame(grid)
        land = found.is_land(lonlat)
        values = []
        for step in slices:
            current = step.sample(lonlat, land_still=False)
            current[land] = np.nan
            values.append(current)
        return np.asarray(seconds, dtype=float), np.stack(values)
    field = world.planning_spec(inputs, datasets).field
    knots, fields = (
        (field.times, field.frames) if isinstance(field, TimeVaryingField) else ((0.0,), (field,))
    )
    if geographic and data.kind != "uniform":
        # Linear and grid fields of a lon/lat scenario live in the planner's projected metres.
        planning_frame = inputs.frame
        assert planning_frame is not None
        local = planning_frame.to_local(grid)
        values = [_east_north(planning_frame, grid, f.sample(local)) for f in fields]
    else:
        values = [np.asarray(f.sample(grid), dtype=float) for f in fields]
    return np.asarray(knots, dtype=float), np.stack(values)


def _field_lattice(
    scenario: dict[str, Any],
    frame: Frame,
    datasets: DatasetStore | None = None,
    end: float = 0.0,
    at: float | None = None,
) -> dict[str, Any] | None:
    """The current at the nodes of a coarse lattice over the region, or None if not drawable
    (caller-given travel times, or a dataset no longer stored).

    ``u``/``v`` are the current at ``at`` (the mission start without it). A current that
    changes in time also gets ``times`` and ``frames`` (`map_time.frame_times` over [0,
    ``end``], the mission's latest finish) and ``t``, the time of ``u``/``v``; its speed scale
    spans every frame, so colours and lengths compare across times."""
    if not scenario.get("field") or scenario.get("cost_matrix") is not None:
        return None
    inputs = _planning_inputs(scenario)
    if inputs is None:
        return None
    grid, nx, _ = _lattice(scenario["region"])
    samples = _field_samples(inputs, grid, frame, datasets)
    if samples is None:
        return None
    knots, values = samples
    varying = len(knots) > 1
    times = map_time.frame_times(knots.tolist(), end) if varying else []
    shown = map_time.interpolate(knots, values, 0.0 if at is None else at)
    series = [map_time.interpolate(knots, values, t) for t in times]
    grid = frame(grid)
    water = np.isfinite(shown).all(axis=1)
    if not water.any():
        return None
    speeds = [np.hypot(c[water, 0], c[water, 1]) for c in [shown, *series]]
    top = max(float(s.max()) for s in speeds)
    low = min(float(s.min()) for s in speeds)
    # One speed everywhere (a uniform current): scale the colours from calm water up to it.
    bottom = low if top - low > 1e-9 * max(top, 1.0) else 0.0
    # Affine frames keep the lattice regular: its steps in the map's units.
    spacing = [float(grid[1, 0] - grid[0, 0]), float(grid[nx, 1] - grid[0, 1])]
    out: dict[str, Any] = {
        "points": grid[water].round(6).tolist(),
        "u": shown[water, 0].round(6).tolist(),
        "v": shown[water, 1].round(6).tolist(),
        "speed_min": bottom,
        "speed_max": top,
        "spacing": spacing,
    }
    if varying:
        digits = map_time.FRAME_DIGITS
        out["t"] = 0.0 if at is None else float(at)
        out["times"] = [round(t, 3) for t in times]
        out["frames"] = [
            {"u": c[water, 0].round(digits).tolist(), "v": c[water, 1].round(digits).tolist()}
            for c in series
        ]
    return out


def _land(
    scenario: dict[str, Any], extent: list[float], datasets: DatasetStore | None, geographic: bool
) -> tuple[list[list[list[list[float]]]], str | None]:
    """A dataset's land (its nodes without a value, each owning the cell halfway to its
    neighbours, as `currents.CurrentSlice.is_land` decides) inside ``extent``, as polygons of
    rings in lon/lat; and how the planner treated it ("obstacle" or "still"), None without."""
    field = scenario.get("field") or {}
    if field.get("kind") != "dataset" or not geographic or scenario.get("cost_matrix"):
        return [], None
    inputs = _planning_inputs(scenario)
    if inputs is None:
        return [], None
    try:
        found = frames.dataset_slice(inputs, datasets)
    except MissionError:
        return [], None
    assert found is not None and isinstance(inputs.field, DatasetField)
    import shapely

    lon, lat = found.lon, found.lat
    # Cell edges: halfway between nodes, the grid's own bounds at its ends.
    lon_edges = np.concatenate([[lon[0]], 0.5 * (lon[1:] + lon[:-1]), [lon[-1]]])
    lat_edges = np.concatenate([[lat[0]], 0.5 * (lat[1:] + lat[:-1]), [lat[-1]]])
    x0, y0, x1, y1 = extent
    cols = np.flatnonzero((lon_edges[1:] >= x0) & (lon_edges[:-1] <= x1))
    rows = np.flatnonzero((lat_edges[1:] >= y0) & (lat_edges[:-1] <= y1))
    land = ~(np.isfinite(found.u) & np.isfinite(found.v))
    boxes = []
    for j in rows:
        # Runs of land along the row become one box each: far fewer shapes to merge.
        line = np.concatenate([[False], land[j, cols], [False]]).astype(np.int8)
        starts = np.flatnonzero(np.diff(line) == 1)
        stops = np.flatnonzero(np.diff(line) == -1)
        for a, b in zip(starts, stops, strict=True):
            boxes.append(
                shapely.box(
                    lon_edges[cols[a]], lat_edges[j], lon_edges[cols[b - 1] + 1], lat_edges[j + 1]
                )
            )
    # The dataset's outside counts as land too (is_land says so), up to the extent's edge.
    outside = shapely.box(x0, y0, x1, y1).difference(
        shapely.box(lon_edges[0], lat_edges[0], lon_edges[-1], lat_edges[-1])
    )
    shapes = [*boxes, outside]
    merged = shapely.union_all(shapes).intersection(shapely.box(x0, y0, x1, y1))
    polygons = []
    for poly in getattr(merged, "geoms", [merged]):
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        rings = [np.asarray(poly.exterior.coords)[:-1].round(6).tolist()]
        rings += [np.asarray(h.coords)[:-1].round(6).tolist() for h in poly.interiors]
        polygons.append(_oriented(rings))
    return polygons, inputs.field.land


def _stops(properties: dict[str, Any]) -> list[dict[str, Any]]:
    """Each visited target with its ETA: the route's ``arrival`` times when it has them (they
    include waits and service), else leg k ending at the k-th target after the legs before."""
    arrival = properties.get("arrival")
    if arrival and len(arrival) == len(properties["targets"]):
        etas = [float(a) for a in arrival]
    else:
        etas = np.cumsum(properties.get("leg_times") or []).tolist()
    return [
        {"target": t, "eta": float(eta)}
        for t, eta in zip(properties["targets"], etas, strict=False)
    ]


def _waypoint_etas(properties: dict[str, Any], points: int) -> list[float | None] | None:
    """The time at each coordinate of a route (s after the start)."""
    eta = properties.get("eta")
    if not eta or len(eta) != points:
        return None
    return [None if e is None else round(float(e), 3) for e in eta]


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


def _field_note(scenario: dict[str, Any], field: Any, frame: Frame | None) -> str | None:
    """Why no current is drawn (None when one is)."""
    if field is not None:
        return None
    if scenario.get("cost_matrix") is not None or not scenario.get("field"):
        return "none: the travel times were given by the caller"
    if frame is None:
        return "none: a local frame without an origin cannot be placed on this map"
    if (scenario.get("field") or {}).get("kind") == "dataset":
        return (
            "none: the dataset is not at hand (the API keeps one for its TTL; plot needs "
            "--currents FILE.nc)"
        )
    return "none: a field kind this map cannot sample"


LEGEND_FIGURES = (
    "algorithm",
    "seed",
    "objective",
    "objective_kind",
    "total_time",
    "makespan",
    "lower_bound",
    "q",
    "bound_method",
    "gap",
    "optimal",
    "paper_lower_bound",
    "paper_q",
    "prizes_lost",
    "start_time",
)
"""Summary members the legend shows (those a result lacks are null)."""


def map_layers(
    scenario: dict[str, Any],
    result: dict[str, Any],
    datasets: DatasetStore | None = None,
    at: float | None = None,
) -> dict[str, Any]:
    """The layers of a job's map from its scenario (wire dict) and result FeatureCollection.

    Parameters
    ----------
    scenario : dict
        The scenario as the job received it (wire JSON).
    result : dict
        Its result FeatureCollection (with ``summary``).
    datasets : DatasetStore, optional
        Where a ``dataset`` field's file is (the job's store): its currents and land are drawn
        from the same slice the planner used. Without it (or once the dataset expired) the map
        leaves the field and land out rather than guessing.
    at : float, optional
        A time (s after the mission start): the field's ``u``/``v`` are the current then, and
        ``at`` gives every vehicle's position then (`map_time.position_at`).

    Returns
    -------
    dict
        JSON-able layers: ``extent``, ``field``, ``obstacles``, ``land``, ``routes`` (each
        with its ``track`` in time), ``targets``, ``legend``, the frame's ``crs``, ``axes``
        and ``aspect``, ``time_dependent`` (the current changes in time: the field has
        ``frames``) and, with ``at``, ``at``.
    """
    summary = result.get("summary", {})
    skipped = set(summary.get("skipped") or [])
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
                    "etas": _waypoint_etas(p, len(line)),
                    "track": map_time.track(p, line),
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
                    "skipped": p["target"] in skipped or bool(p.get("skipped")),
                }
            )
    frame = _frame(scenario, geographic)
    mid_lat = 0.0
    extent = _extent(drawn, scenario, frame, geographic)
    if geographic:
        mid_lat = 0.5 * (extent[1] + extent[3])
    land, land_is = _land(scenario, extent, datasets, geographic)
    end = map_time.finish([r["track"] for r in routes])
    field = _field_lattice(scenario, frame, datasets, end, at) if frame else None
    listed = {t["id"] for t in targets}
    for t in scenario.get("targets", []):
        # A skipped target the result leaves out is still drawn (where the scenario put it).
        if t.get("id") in skipped and t["id"] not in listed and frame is not None:
            targets.append(
                {
                    "id": t["id"],
                    "position": frame(np.asarray(t["position"]))[0].tolist(),
                    "demands": list(t.get("demands", [])),
                    "visited_by": {},
                    "skipped": True,
                }
            )
    layers = {
        "name": scenario.get("name"),
        "crs": crs,
        "axes": (
            ["longitude (°E)", "latitude (°N)"] if geographic else ["x east (m)", "y north (m)"]
        ),
        # Degrees of longitude shrink with latitude: the renderers stretch y by this factor so
        # that a metre is as long east as north (an equirectangular view, no tiles needed).
        "aspect": 1.0 / math.cos(math.radians(mid_lat)) if geographic else 1.0,
        "extent": extent,
        "field": field,
        "obstacles": _obstacles(scenario, frame) if frame else [],
        "land": land,
        "land_is": land_is,
        "field_note": _field_note(scenario, field, frame),
        "colours": {"land": LAND_COLOUR, "obstacle": OBSTACLE_COLOUR, "sea": SEA_COLOUR},
        "routes": routes,
        "targets": targets,
        "legend": {k: summary.get(k) for k in LEGEND_FIGURES},
        "skipped": sorted(skipped),
        "time_dependent": bool(summary.get("time_dependent")) or bool(field and "frames" in field),
    }
    if at is not None:
        layers["at"] = {
            "t": float(at),
            "positions": [
                {
                    "vehicle": r["vehicle"],
                    "colour": r["colour"],
                    "position": map_time.position_at(r["track"], r["coordinates"][0], at),
                }
                for r in routes
            ],
        }
    return layers
