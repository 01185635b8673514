"""The scenario: region, grid, current field, obstacles, targets, vehicles (contract section 2).

Units are metres, seconds and m/s in a local east/north frame (x east, y north), or, with
``"crs": "EPSG:4326"``, positions, vertices and the region in [lon, lat] degrees (section 2b;
`schemas.frames` defines the local projection the planner then works in). Every number
must be finite; every size is capped by a constant of `driftfleet.limits`, so the OpenAPI document
states the limits. Cross-field rules (ids unique, positions inside the region, capabilities
available, grid fields rectangular and covering the region, cost matrices complete, a field
that changes in time holding one value per increasing time) are checked here too and reported
with the exact path of the culprit, e.g. ``scenario.targets.3.position``.
Rules that need the planner (a position inside an obstacle cell, a demand nobody can reach) are
checked by the job layer and reported with the same kind of path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta
from typing import Annotated, Any, ClassVar, Literal

from driftfleet.schemas import frames
from driftfleet_client.models import Model, Platform
from pydantic import (
    AwareDatetime,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    WrapValidator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from driftfleet import limits

Real = Annotated[float, Strict()]
"""A JSON number (an integer is fine); strings and booleans are refused, not coerced."""
Coordinate = Annotated[float, Strict(), Field(ge=-limits.MAX_COORDINATE, le=limits.MAX_COORDINATE)]
Point = Annotated[tuple[Coordinate, Coordinate], Field(description="[x, y] in metres")]
Velocity = Annotated[
    tuple[
        Annotated[float, Strict(), Field(ge=-limits.MAX_CURRENT, le=limits.MAX_CURRENT)],
        Annotated[float, Strict(), Field(ge=-limits.MAX_CURRENT, le=limits.MAX_CURRENT)],
    ],
    Field(description="[u, v] in m/s (east, north)"),
]
Identifier = Annotated[
    str,
    Field(
        min_length=1,
        max_length=limits.MAX_ID_LENGTH,
        pattern=r"^[A-Za-z0-9_.:\-]+$",
        description="Letters, digits and _ . : -",
    ),
]


ErrorItem = tuple[tuple[str | int, ...], str, str, Any]
"""(loc, code, message, input) of one cross-field error."""


def raise_at(errors: list[ErrorItem], title: str) -> None:
    """Raise one ValidationError holding each (loc, code, message, input), if any."""
    if not errors:
        return
    raise ValidationError.from_exception_data(
        title,
        [
            InitErrorDetails(
                type=PydanticCustomError(code, message.replace("{", "(").replace("}", ")")),
                loc=loc,
                input=value,
            )
            for loc, code, message, value in errors
        ],
    )


class Region(Model):
    x_min: Coordinate = 0.0
    y_min: Coordinate = 0.0
    x_max: Coordinate = 1000.0
    y_max: Coordinate = 1000.0

    @model_validator(mode="after")
    def _ordered(self) -> Region:
        errors: list[ErrorItem] = []
        if self.x_max <= self.x_min:
            errors.append((("x_max",), "region_order", "x_max must exceed x_min", self.x_max))
        if self.y_max <= self.y_min:
            errors.append((("y_max",), "region_order", "y_max must exceed y_min", self.y_max))
        raise_at(errors, "Region")
        return self

    def contains(self, p: tuple[float, float]) -> bool:
        return self.x_min <= p[0] <= self.x_max and self.y_min <= p[1] <= self.y_max


class GridSpec(Model):
    cell_size: Real = Field(
        10.0,
        ge=0.01,
        le=1e6,
        description="Cell edge length in metres; the region may hold at most "
        f"{limits.MAX_CELLS:,} cells (ceil(width / cell_size) * ceil(height / cell_size)). "
        "The limit bounds planning time (one Dijkstra run over the cells per target and "
        "distinct speed), not memory: a job keeps only the matrix and the legs it uses",
    )
    planner: Literal["anyangle", "stencil"] = Field(
        "anyangle",
        description="Path planner: 'anyangle' (default) searches routes of any heading "
        "between cell centres and refines the legs used (within 0.5 % of the continuous "
        "optimum on the paper's field); 'stencil' is the stencil-graph Dijkstra of the paper "
        "(with `stencil` directions per cell)",
    )
    stencil: Literal[8, 16, 32] = Field(
        16,
        description="Move directions per cell for the 'stencil' planner: 8 (the paper's "
        "Fig. 1), 16 or 32; ignored by 'anyangle'",
    )


def _instant_text(value: Any) -> Any:
    # pydantic would read a number as a Unix time; the contract's instants are RFC 3339 text.
    if isinstance(value, str | datetime):
        return value
    raise ValueError("must be an RFC 3339 instant, e.g. 2026-06-01T06:00:00Z")


Instant = Annotated[AwareDatetime, BeforeValidator(_instant_text)]
"""An RFC 3339 instant with an offset (``Z`` or ``+hh:mm``)."""
TimeValue = Annotated[float, Strict(), Field(ge=-limits.MAX_TIME, le=limits.MAX_TIME)] | Instant
"""A time: seconds after the mission start, or an RFC 3339 instant when ``start_time`` is set
(the scenario turns every instant into seconds once it is validated)."""


FIELD_TIMES_DESCRIPTION = (
    "A current that changes in time: its times, strictly increasing, in seconds after the "
    "mission start or as RFC 3339 instants when start_time is set. Every value of the field is "
    "then a list with one entry per time; the current is linear in time between two times and "
    "held before the first and after the last. One time is a current that does not change. "
    f"At most {limits.MAX_FIELD_TIMES:,} times; omit for a current that does not change"
)
FieldTimes = Annotated[list[TimeValue], Field(min_length=1, max_length=limits.MAX_FIELD_TIMES)]

_VALUES = ConfigDict(allow_inf_nan=False)


def is_per_time(value: Any, depth: int) -> bool:
    """Whether ``value`` is a list of values, one per time, rather than one value whose lists
    nest ``depth`` deep ([u, v]: 1; a 2x2 gradient or a grid's rows: 2). Only the first
    entries are looked at: the value's own validation reports anything else."""
    for _ in range(depth):
        if not isinstance(value, list | tuple) or not value:
            return False
        value = value[0]
    return isinstance(value, list | tuple)


def one_or_per_time(one: Any, depth: int) -> Any:
    """A field value given once (``one``, lists nesting ``depth`` deep) or once per time (a
    list of them, with the field's ``times``).

    Validated as whichever of the two the value's shape is, so an error keeps the path it has
    without times (``velocity.1``, not a union member's name) and a field without times
    validates exactly as before; the OpenAPI document shows both shapes."""
    per_time = Annotated[list[one], Field(min_length=1, max_length=limits.MAX_FIELD_TIMES)]
    single, series = TypeAdapter(one, config=_VALUES), TypeAdapter(per_time, config=_VALUES)

    def validate(value: Any, _: Any) -> Any:
        return (series if is_per_time(value, depth) else single).validate_python(value)

    return Annotated[one | per_time, WrapValidator(validate)]


class UniformField(Model):
    kind: Literal["uniform"] = "uniform"
    velocity: one_or_per_time(Velocity, 1) = Field(  # type: ignore[valid-type]
        description="[u, v] in m/s (east, north); with times, one [u, v] per time"
    )
    times: FieldTimes | None = Field(None, description=FIELD_TIMES_DESCRIPTION)

    PER_TIME: ClassVar[dict[str, int]] = {"velocity": 1}
    """The values given once per time with ``times``, and how deep one of them nests."""


Gradient = Annotated[float, Strict(), Field(ge=-1e3, le=1e3)]
GradientMatrix = tuple[tuple[Gradient, Gradient], tuple[Gradient, Gradient]]


class LinearField(Model):
    """v_c(x, y) = gradient @ [x, y] + offset; the paper's field is this with
    gradient [[3e-4, 2e-4], [-2e-4, 3e-4]] and offset 0."""

    kind: Literal["linear"] = "linear"
    gradient: one_or_per_time(GradientMatrix, 2) = Field(  # type: ignore[valid-type]
        description="[[du/dx, du/dy], [dv/dx, dv/dy]] in 1/s; with times, one matrix per time"
    )
    offset: one_or_per_time(Velocity, 1) = Field(  # type: ignore[valid-type]
        (0.0, 0.0),
        description="[u, v] in m/s; with times, one [u, v] per time (omitted: 0 at every time)",
    )
    times: FieldTimes | None = Field(None, description=FIELD_TIMES_DESCRIPTION)

    PER_TIME: ClassVar[dict[str, int]] = {"gradient": 2, "offset": 1}


FieldRow = Annotated[
    list[Annotated[float, Strict(), Field(ge=-limits.MAX_CURRENT, le=limits.MAX_CURRENT)]],
    Field(min_length=2, max_length=limits.MAX_FIELD_NODES_PER_AXIS),
]
FieldArray = Annotated[
    list[FieldRow], Field(min_length=2, max_length=limits.MAX_FIELD_NODES_PER_AXIS)
]
MAX_SHAPE_ERRORS = 10
"""Shape errors reported of a grid field given per time (its arrays may hold many rows)."""


class GridField(Model):
    """Sampled current: u[j][i], v[j][i] at (origin_x + i*spacing, origin_y + j*spacing),
    interpolated bilinearly. It must cover the whole region: outside it is an error, not zero.
    With times, u[k][j][i] and v[k][j][i] at time k, every time of one shape."""

    kind: Literal["grid"] = "grid"
    origin: Point = (0.0, 0.0)
    spacing: Real = Field(gt=0, le=1e6)
    u: one_or_per_time(FieldArray, 2) = Field(  # type: ignore[valid-type]
        description="u[j][i], m/s; with times, u[k][j][i] at time k"
    )
    v: one_or_per_time(FieldArray, 2) = Field(  # type: ignore[valid-type]
        description="v[j][i], m/s; with times, v[k][j][i] at time k"
    )
    times: FieldTimes | None = Field(
        None,
        description=FIELD_TIMES_DESCRIPTION + "; rows x columns x times at most "
        f"{limits.MAX_FIELD_TIME_NODES:,}",
    )

    PER_TIME: ClassVar[dict[str, int]] = {"u": 2, "v": 2}

    @model_validator(mode="after")
    def _rectangular(self) -> GridField:
        timed = is_per_time(self.u, 2), is_per_time(self.v, 2)
        if any(timed):
            raise_at(self._per_time_shapes(timed), "GridField")
            return self
        errors: list[ErrorItem] = []
        width = len(self.u[0])
        for name, rows in (("u", self.u), ("v", self.v)):
            for j, row in enumerate(rows):
                if len(row) != width:
                    errors.append(
                        (
                            (name, j),
                            "ragged_grid",
                            f"row {j} of {name} has {len(row)} values, row 0 of u has {width}",
                            len(row),
                        )
                    )
        if len(self.v) != len(self.u):
            errors.append(
                (
                    ("v",),
                    "grid_shape",
                    f"v has {len(self.v)} rows, u has {len(self.u)}",
                    len(self.v),
                )
            )
        raise_at(errors, "GridField")
        return self

    def _per_time_shapes(self, timed: tuple[bool, bool]) -> list[ErrorItem]:
        """u and v given per time: both so, every time of one shape, the nodes bounded."""
        if not all(timed):
            return [
                (
                    ("v" if timed[0] else "u",),
                    "grid_shape",
                    "u and v are both given per time ([time][row][col]) or neither is",
                    None,
                )
            ]
        errors: list[ErrorItem] = []
        rows, width = len(self.u[0]), len(self.u[0][0])
        for name, series in (("u", self.u), ("v", self.v)):
            for k, frame in enumerate(series):
                if len(frame) != rows:
                    errors.append(
                        (
                            (name, k),
                            "grid_shape",
                            f"{name} at time {k} has {len(frame)} rows, u at time 0 has {rows}",
                            len(frame),
                        )
                    )
                errors += [
                    (
                        (name, k, j),
                        "ragged_grid",
                        f"row {j} of {name} at time {k} has {len(row)} values, row 0 of u at "
                        f"time 0 has {width}",
                        len(row),
                    )
                    for j, row in enumerate(frame)
                    if len(row) != width
                ]
                if len(errors) >= MAX_SHAPE_ERRORS:
                    return errors[:MAX_SHAPE_ERRORS]
        if len(self.v) != len(self.u):
            errors.append(
                (("v",), "grid_shape", f"v has {len(self.v)} times, u has {len(self.u)}", None)
            )
        nodes = rows * width * len(self.u)
        if nodes > limits.MAX_FIELD_TIME_NODES:
            errors.append(
                (
                    ("u",),
                    "too_many_nodes",
                    f"{rows} x {width} nodes at {len(self.u)} times are {nodes:,}, more than "
                    f"the limit of {limits.MAX_FIELD_TIME_NODES:,} (rows x columns x times)",
                    nodes,
                )
            )
        return errors

    @property
    def extent(self) -> tuple[float, float, float, float]:
        first = self.u[0] if is_per_time(self.u, 2) else self.u
        ny, nx = len(first), len(first[0])
        x0, y0 = self.origin
        return x0, y0, x0 + (nx - 1) * self.spacing, y0 + (ny - 1) * self.spacing


VARYING = "varying"
"""A dataset field's ``time`` that reads the current in time (DESIGN 2c "Time")."""
DATASET_ID_PATTERN = r"^[0-9a-f]{64}$"
"""Dataset ids are the SHA-256 of the uploaded file's bytes, in hex."""


class DatasetField(Model):
    """Currents from an uploaded NetCDF dataset (``POST /v1/datasets``), resampled onto the
    planning grid; cells where the dataset has no value are land."""

    kind: Literal["dataset"] = "dataset"
    id: str = Field(pattern=DATASET_ID_PATTERN, description="The id POST /v1/datasets answered")
    u: str | None = Field(
        None,
        max_length=limits.MAX_NAME_LENGTH,
        description="Eastward velocity variable; default: found by CF "
        "standard_name, else uo, water_u, u",
    )
    v: str | None = Field(
        None,
        max_length=limits.MAX_NAME_LENGTH,
        description="Northward velocity variable; default as for u",
    )
    time: str | None = Field(
        None,
        max_length=64,
        description="ISO 8601 instant, nearest is used; default the first. "
        f'"{VARYING}": the current changes in time, read from the file\'s time axis from '
        "start_time (then required) on: every step from the last at or before start_time (the "
        "first if all are later) to the end of the data, at most "
        f"{limits.MAX_FIELD_TIMES:,} steps, and planning cell corners x steps at most "
        f"{limits.MAX_FIELD_TIME_NODES:,}",
    )
    depth: Annotated[float, Strict(), Field(ge=-1e5, le=1e5)] | None = Field(
        None, description="Metres, nearest is used; default the shallowest"
    )
    land: Literal["obstacle", "still"] = Field(
        "obstacle", description="Cells without data: blocked (obstacle) or still water"
    )

    @property
    def varying(self) -> bool:
        """Whether the current is read in time (``"time": "varying"``)."""
        return self.time == VARYING

    @model_validator(mode="after")
    def _instant(self) -> DatasetField:
        if self.time is not None and not self.varying:
            try:
                datetime.fromisoformat(self.time.replace("Z", "+00:00"))
            except ValueError:
                raise_at(
                    [
                        (
                            ("time",),
                            "iso8601",
                            f"{self.time!r} is not an ISO 8601 instant",
                            self.time,
                        )
                    ],
                    "DatasetField",
                )
        return self


CurrentField = Annotated[
    UniformField | LinearField | GridField | DatasetField, Field(discriminator="kind")
]


class RectangleObstacle(Model):
    kind: Literal["rectangle"] = "rectangle"
    x: tuple[Coordinate, Coordinate] = Field(description="[x_min, x_max]")
    y: tuple[Coordinate, Coordinate] = Field(description="[y_min, y_max]")

    @model_validator(mode="after")
    def _ordered(self) -> RectangleObstacle:
        errors: list[ErrorItem] = []
        for name, (lo, hi) in (("x", self.x), ("y", self.y)):
            if hi <= lo:
                errors.append(((name,), "interval_order", f"{name}[1] must exceed {name}[0]", hi))
        raise_at(errors, "RectangleObstacle")
        return self


class PolygonObstacle(Model):
    """A simple polygon; the closing edge is implied (do not repeat the first vertex)."""

    kind: Literal["polygon"] = "polygon"
    vertices: list[Point] = Field(min_length=3, max_length=limits.MAX_POLYGON_VERTICES)

    @model_validator(mode="after")
    def _area(self) -> PolygonObstacle:
        xs = [p[0] for p in self.vertices]
        ys = [p[1] for p in self.vertices]
        n = len(xs)
        area = 0.5 * sum(xs[i] * ys[(i + 1) % n] - xs[(i + 1) % n] * ys[i] for i in range(n))
        if area == 0.0:
            raise_at([(("vertices",), "degenerate_polygon", "polygon has zero area", n)], "Polygon")
        return self


Ring = Annotated[list[Point], Field(min_length=4, max_length=limits.MAX_POLYGON_VERTICES)]
PolygonRings = Annotated[list[Ring], Field(min_length=1, max_length=limits.MAX_POLYGON_RINGS)]


class PolygonGeometry(Model):
    type: Literal["Polygon"]
    coordinates: PolygonRings = Field(description="RFC 7946: exterior ring, then holes")


class MultiPolygonGeometry(Model):
    type: Literal["MultiPolygon"]
    coordinates: Annotated[
        list[PolygonRings], Field(min_length=1, max_length=limits.MAX_POLYGON_RINGS)
    ]


class GeoJSONObstacle(Model):
    """A GeoJSON Polygon or MultiPolygon (holes allowed: a harbour inside an exclusion zone)
    in the scenario's frame; rings are closed (first position repeated last)."""

    kind: Literal["geojson"] = "geojson"
    geometry: Annotated[PolygonGeometry | MultiPolygonGeometry, Field(discriminator="type")]

    @model_validator(mode="after")
    def _valid(self) -> GeoJSONObstacle:
        import shapely
        from shapely.geometry import shape

        errors: list[ErrorItem] = []
        polygons = (
            self.geometry.coordinates
            if isinstance(self.geometry, MultiPolygonGeometry)
            else [self.geometry.coordinates]
        )
        for p, rings in enumerate(polygons):
            for r, ring in enumerate(rings):
                if tuple(ring[0]) != tuple(ring[-1]):
                    loc: tuple[str | int, ...] = ("geometry", "coordinates")
                    loc += (p, r) if isinstance(self.geometry, MultiPolygonGeometry) else (r,)
                    errors.append(
                        (loc, "open_ring", "a ring must end at its first position", list(ring[-1]))
                    )
        raise_at(errors, "GeoJSONObstacle")
        geometry = shape(self.geometry.model_dump())
        if not shapely.is_valid(geometry) or geometry.area == 0.0:
            reason = shapely.is_valid_reason(geometry) if geometry.area else "zero area"
            raise_at(
                [(("geometry",), "invalid_geometry", f"invalid polygon: {reason}", None)],
                "GeoJSONObstacle",
            )
        return self


Obstacle = Annotated[
    RectangleObstacle | PolygonObstacle | GeoJSONObstacle, Field(discriminator="kind")
]


class Target(Model):
    id: Identifier
    position: Point
    demands: list[Identifier] = Field(
        min_length=1,
        max_length=limits.MAX_DEMANDS_PER_TARGET,
        description="Capabilities that must each visit this target once",
    )
    service_time: Real = Field(
        0.0,
        ge=0,
        le=limits.MAX_TIME,
        description="Seconds each visiting vehicle spends at the target (a cast, a sample)",
    )
    time_window: tuple[TimeValue | None, TimeValue | None] | None = Field(
        None,
        description="[earliest, latest]: service may start from earliest (a vehicle arriving "
        "early waits) and the vehicle must arrive by latest; either may be null. Seconds "
        "after the mission start, or RFC 3339 instants when start_time is set",
    )
    prize: Real | None = Field(
        None,
        ge=0,
        le=limits.MAX_TIME,
        description="Seconds: makes the target optional; skipping it adds the prize to the "
        "objective. Null: required. Only for a target with one demand",
    )

    @property
    def window(self) -> tuple[float, float]:
        """``(earliest, latest)`` in seconds after the mission start, ``(0, inf)`` where open
        (valid once the scenario has normalised its instants)."""
        early, late = self.time_window or (None, None)
        return (
            0.0 if early is None else float(early),  # type: ignore[arg-type]
            math.inf if late is None else float(late),  # type: ignore[arg-type]
        )


class Vehicle(Model):
    id: Identifier
    position: Point
    capability: Identifier
    speed: Real = Field(1.0, gt=0, le=limits.MAX_SPEED, description="Speed through water, m/s")
    endurance: Real | None = Field(
        None,
        gt=0,
        le=limits.MAX_TIME,
        description="Longest route, s: travel plus service time, final leg to `end` included; "
        "null for no limit",
    )
    end: Point | None = Field(
        None,
        description="Recovery point [x, y] the route must finish at (the ship, a dock); null "
        "for an open route. With a cost_matrix, the node '<vehicle id>:end' gives the times "
        "to it",
    )
    available_from: TimeValue = Field(
        0.0,
        description="When the vehicle sets off: seconds after the mission start, or an RFC "
        "3339 instant when start_time is set",
    )

    @property
    def release(self) -> float:
        """``available_from`` in seconds after the mission start (valid once the scenario has
        normalised its instants)."""
        return float(self.available_from)  # type: ignore[arg-type]

    platform: Platform = Field(
        "surface",
        description="What the vehicle is, for its exports: a QGroundControl plan's vehicleType "
        "(surface boat, submarine, multirotor, fixed wing); planning ignores it",
    )


END_NODE_SUFFIX = ":end"
"""A vehicle's recovery point is node ``<vehicle id>:end`` of a caller-given cost matrix."""


def end_node(vehicle: Vehicle) -> str:
    """The cost-matrix node of ``vehicle``'s recovery point."""
    return vehicle.id + END_NODE_SUFFIX


TimeEntry = Annotated[float, Strict(), Field(ge=0, le=limits.MAX_TIME)] | None


class CostMatrix(Model):
    """Travel times given by the caller; null marks an unreachable pair."""

    nodes: list[Identifier] = Field(
        min_length=2,
        max_length=limits.MAX_TARGETS + 2 * limits.MAX_VEHICLES,
        description="Every target id and every vehicle id, each once, and '<vehicle id>:end' "
        "for each vehicle with an `end` (only the columns into these nodes are read)",
    )
    times: list[
        Annotated[list[TimeEntry], Field(max_length=limits.MAX_TARGETS + 2 * limits.MAX_VEHICLES)]
    ] = Field(max_length=limits.MAX_TARGETS + 2 * limits.MAX_VEHICLES, description="times[i][j], s")

    @model_validator(mode="after")
    def _square(self) -> CostMatrix:
        n = len(self.nodes)
        errors: list[ErrorItem] = []
        if len(self.times) != n:
            errors.append(
                (
                    ("times",),
                    "matrix_shape",
                    f"times has {len(self.times)} rows, nodes has {n}",
                    len(self.times),
                )
            )
        for i, row in enumerate(self.times):
            if len(row) != n:
                errors.append(
                    (
                        ("times", i),
                        "matrix_shape",
                        f"row {i} has {len(row)} entries, expected {n}",
                        len(row),
                    )
                )
            elif i < n and row[i] not in (0, 0.0):
                errors.append(
                    (("times", i, i), "matrix_diagonal", "diagonal entries must be 0", row[i])
                )
        seen: dict[str, int] = {}
        for i, node in enumerate(self.nodes):
            if node in seen:
                errors.append((("nodes", i), "duplicate_id", f"node {node!r} listed twice", node))
            seen[node] = i
        raise_at(errors, "CostMatrix")
        return self


Crs = Literal["local", "EPSG:4326"]
LonLat = Annotated[
    tuple[
        Annotated[float, Strict(), Field(ge=-180, le=180)],
        Annotated[float, Strict(), Field(ge=-frames.MAX_ABS_LATITUDE, le=frames.MAX_ABS_LATITUDE)],
    ],
    Field(description="[lon, lat] degrees (WGS 84)"),
]


class PlanningInputs(Model):
    """Exactly what determines a stencil graph: the part of a scenario a fan-out chunk needs."""

    crs: Crs = "local"
    origin: LonLat | None = None
    region: Region
    grid: GridSpec
    field: CurrentField
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=limits.MAX_OBSTACLES)
    start_time: Instant | None = Field(
        None, description="The mission start; only when a dataset field is read in time"
    )

    @property
    def frame(self) -> frames.Frame | None:
        return frame_of(self.crs, self.origin, self.region)

    @model_validator(mode="after")
    def _times(self) -> PlanningInputs:
        errors: list[ErrorItem] = []
        normalise_field_times(self.field, self.start_time, errors)
        raise_at(errors, "PlanningInputs")
        return self


def seconds_after(
    start: datetime | None,
    value: float | datetime | None,
    loc: tuple[str | int, ...],
    errors: list[ErrorItem],
) -> float | None:
    """``value`` in seconds after ``start``: itself when it already is, None (with an error)
    for an instant without a start or too far from it."""
    if not isinstance(value, datetime):
        return value
    if start is None:
        errors.append((loc, "needs_start_time", "an RFC 3339 instant needs start_time", str(value)))
        return None
    out = (value - start).total_seconds()
    if abs(out) > limits.MAX_TIME:
        errors.append((loc, "time_range", "instant too far from start_time", str(value)))
        return None
    return out


def field_seconds(field: UniformField | LinearField | GridField) -> tuple[float, ...] | None:
    """A field's ``times`` in seconds after the mission start (valid once the scenario has
    normalised its instants); None for a current that does not change."""
    if field.times is None:
        return None
    return tuple(float(t) for t in field.times)  # type: ignore[arg-type]


PER_TIME_NOUNS = {
    "velocity": "[u, v]",
    "offset": "[u, v]",
    "gradient": "2x2 matrix",
    "u": "array [row][col]",
    "v": "array [row][col]",
}


def normalise_field_times(
    field: CurrentField | None, start: datetime | None, errors: list[ErrorItem]
) -> None:
    """A current that changes in time, checked and its times made seconds after ``start``
    (in place, as every time of the scenario): increasing times, one value per time, values
    per time only with times; a dataset read in time needs ``start``."""
    if field is None:
        return
    if isinstance(field, DatasetField):
        if field.varying and start is None:
            errors.append(
                (
                    ("start_time",),
                    "needs_start_time",
                    f'a dataset field with "time": "{VARYING}" needs start_time: the file\'s '
                    "time axis is read from the mission start on",
                    None,
                )
            )
        return
    given = {
        name: is_per_time(getattr(field, name), depth)
        for name, depth in field.PER_TIME.items()
        if name in field.model_fields_set
    }
    if field.times is None:
        errors.extend(
            (
                ("field", name),
                "needs_times",
                f"{name} is given per time (a list of {PER_TIME_NOUNS[name]}): give the "
                "field's times too, one per value",
                None,
            )
            for name, per_time in given.items()
            if per_time
        )
        return
    seconds = [
        seconds_after(start, t, ("field", "times", k), errors) for k, t in enumerate(field.times)
    ]
    if all(t is not None for t in seconds):
        # Frozen models: replaced in place, before anyone else sees it (as time windows).
        object.__setattr__(field, "times", seconds)
        for k in range(1, len(seconds)):
            if seconds[k] <= seconds[k - 1]:  # type: ignore[operator]
                errors.append(
                    (
                        ("field", "times", k),
                        "times_order",
                        f"times must increase: times[{k}] = {seconds[k]:g} s is not after "
                        f"times[{k - 1}] = {seconds[k - 1]:g} s",
                        seconds[k],
                    )
                )
                break
    n = len(field.times)
    if isinstance(field, LinearField) and "offset" not in given:
        # Omitted: 0 at every time, written out so that a dump validates again.
        object.__setattr__(field, "offset", [(0.0, 0.0)] * n)
    for name, per_time in given.items():
        count = len(getattr(field, name))
        if not per_time:
            errors.append(
                (
                    ("field", name),
                    "per_time",
                    f"with times, {name} is a list of {PER_TIME_NOUNS[name]}, one per time "
                    f"(expected {n})",
                    None,
                )
            )
        elif count != n:
            errors.append(
                (
                    ("field", name),
                    "per_time",
                    f"{name} has {count} values, expected {n}: one per time",
                    count,
                )
            )


def frame_of(crs: str, origin: tuple[float, float] | None, region: Region) -> frames.Frame | None:
    """The projection a scenario is planned in; None for a local frame without an origin."""
    if crs == "EPSG:4326":
        return frames.geographic_frame(region.x_min, region.y_min, region.x_max, region.y_max)
    return frames.Frame(*origin) if origin is not None else None


def metric_bounds(crs: str, region: Region) -> tuple[float, float, float, float]:
    """The region in planning metres: itself for a local frame, else its projected box."""
    if crs == "EPSG:4326":
        frame = frame_of(crs, None, region)
        assert frame is not None
        return frames.local_bounds(frame, region.x_min, region.y_min, region.x_max, region.y_max)
    return region.x_min, region.y_min, region.x_max, region.y_max


REGION_MARGIN = 0.1
"""Margin of the region a missing-region error suggests, as a fraction of the positions'
extent (at least two cells, or REGION_MARGIN_MIN_DEG in lon/lat)."""
REGION_MARGIN_MIN_DEG = 0.01

OBSTACLES_DESCRIPTION = (
    f"At most {limits.MAX_OBSTACLES} obstacles; polygon edges may cross at most "
    f"{limits.MAX_POLYGON_ROW_CROSSINGS:,} cell rows in all (the sum over every polygon edge "
    "of |dy| / cell_size + 1), which bounds the time spent rasterising them"
)


class Scenario(Model):
    name: str | None = Field(None, max_length=limits.MAX_NAME_LENGTH)
    crs: Crs = Field(
        "local",
        description='"local" (metres east/north) or "EPSG:4326" '
        "(positions, vertices and region in [lon, lat] degrees)",
    )
    origin: LonLat | None = Field(
        None, description="[lon, lat] of a local frame's (0, 0); makes results WGS 84"
    )
    region: Region = Region()
    grid: GridSpec = GridSpec()
    field: CurrentField | None = Field(None, description="Required unless cost_matrix is given")
    obstacles: list[Obstacle] = Field(
        default_factory=list, max_length=limits.MAX_OBSTACLES, description=OBSTACLES_DESCRIPTION
    )
    targets: list[Target] = Field(min_length=1, max_length=limits.MAX_TARGETS)
    vehicles: list[Vehicle] = Field(min_length=1, max_length=limits.MAX_VEHICLES)
    communication_range: Real | None = Field(
        None, gt=0, le=1e9, description="Metres; null means every vehicle hears every other"
    )
    cost_matrix: CostMatrix | None = None
    start_time: Instant | None = Field(
        None,
        description="RFC 3339 instant of the mission start; then every time in the scenario "
        "may be an instant too, and results carry eta_utc",
    )

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        errors: list[ErrorItem] = []
        self._normalise_times(errors)
        self._check_ids(errors)
        self._check_capabilities(errors)
        if self._check_region_given(errors):
            raise_at(errors, "Scenario")
        if self._check_frame(errors):
            raise_at(errors, "Scenario")
        if self.cost_matrix is None:
            self._check_planning_inputs(errors)
        else:
            self._check_cost_matrix(errors)
        raise_at(errors, "Scenario")
        return self

    def _normalise_times(self, errors: list[ErrorItem]) -> None:
        """Turn every RFC 3339 instant into seconds after ``start_time`` (the one place this
        happens: downstream, every time is seconds) and check the time rules."""

        def seconds(value: float | datetime | None, loc: tuple[str | int, ...]) -> float | None:
            return seconds_after(self.start_time, value, loc, errors)

        normalise_field_times(self.field, self.start_time, errors)
        for i, target in enumerate(self.targets):
            if target.time_window is not None:
                loc = ("targets", i, "time_window")
                early, late = (seconds(v, (*loc, k)) for k, v in enumerate(target.time_window))
                # Frozen models: the validated value is replaced in place, before anyone
                # else sees it.
                object.__setattr__(target, "time_window", (early, late))
                if early is not None and late is not None and early > late:
                    errors.append(
                        (
                            loc,
                            "empty_window",
                            f"earliest {early:g} s is after latest {late:g} s",
                            [early, late],
                        )
                    )
                if late is not None and late < 0:
                    errors.append(
                        (
                            (*loc, 1),
                            "window_closed",
                            f"the window closes {-late:g} s before the mission starts",
                            late,
                        )
                    )
            if target.prize is not None and len(target.demands) != 1:
                errors.append(
                    (
                        ("targets", i, "prize"),
                        "prize_demands",
                        "an optional target (with a prize) must demand exactly one capability; "
                        "split it into one target per demand",
                        target.prize,
                    )
                )
        for k, vehicle in enumerate(self.vehicles):
            loc = ("vehicles", k, "available_from")
            release = seconds(vehicle.available_from, loc)
            object.__setattr__(vehicle, "available_from", 0.0 if release is None else release)
            if release is not None and release < 0:
                errors.append(
                    (loc, "before_start", f"{-release:g} s before the mission start", release)
                )

    def time_windows(self) -> list[tuple[float, float]]:
        """Per target ``(earliest, latest)`` seconds after the start, ``(0, inf)`` if open."""
        return [t.window for t in self.targets]

    def prizes(self) -> list[float]:
        """Per target its prize, ``inf`` for a required target."""
        return [math.inf if t.prize is None else float(t.prize) for t in self.targets]

    def releases(self) -> list[float]:
        """Per vehicle the seconds after the start at which it sets off."""
        return [v.release for v in self.vehicles]

    def _check_region_given(self, errors: list[ErrorItem]) -> bool:
        """A planned scenario without ``region`` is planned over the default 0-1000 m box;
        refuse it (True) where that box cannot be meant: a lon/lat scenario, or positions
        outside it. The message suggests a region around the positions."""
        if self.cost_matrix is not None or "region" in self.model_fields_set:
            return False
        points = [t.position for t in self.targets] + [v.position for v in self.vehicles]
        points += [v.end for v in self.vehicles if v.end is not None]
        geographic = self.crs == "EPSG:4326"
        if not geographic and all(self.region.contains(p) for p in points):
            return False  # the default box holds everything, as it always has
        xs, ys = [p[0] for p in points], [p[1] for p in points]
        floor = REGION_MARGIN_MIN_DEG if geographic else 2 * self.grid.cell_size
        dx = max((max(xs) - min(xs)) * REGION_MARGIN, floor)
        dy = max((max(ys) - min(ys)) * REGION_MARGIN, floor)
        digits = 4 if geographic else 0
        box = {
            "x_min": round(min(xs) - dx, digits),
            "y_min": round(min(ys) - dy, digits),
            "x_max": round(max(xs) + dx, digits),
            "y_max": round(max(ys) + dy, digits),
        }
        why = (
            'a lon/lat scenario ("crs": "EPSG:4326") has no default region'
            if geographic
            else "the default region (0 to 1000 m east and north) does not hold every position"
        )
        errors.append(
            (
                ("region",),
                "missing",
                f"region is required here: {why}; around the positions with a margin it "
                "would be " + ", ".join(f"{k} {v:g}" for k, v in box.items()),
                None,
            )
        )
        return True

    def _check_ids(self, errors: list[ErrorItem]) -> None:
        seen: dict[str, str] = {}
        groups: tuple[tuple[str, Sequence[Target | Vehicle]], ...] = (
            ("targets", self.targets),
            ("vehicles", self.vehicles),
        )
        for kind, items in groups:
            for i, item in enumerate(items):
                if item.id in seen:
                    errors.append(
                        (
                            (kind, i, "id"),
                            "duplicate_id",
                            f"id {item.id!r} is already used by {seen[item.id]}",
                            item.id,
                        )
                    )
                else:
                    seen[item.id] = f"{kind}[{i}]"
        for i, target in enumerate(self.targets):
            if len(set(target.demands)) != len(target.demands):
                errors.append(
                    (
                        ("targets", i, "demands"),
                        "duplicate_demand",
                        f"target {target.id!r} demands a capability twice",
                        target.demands,
                    )
                )

    @property
    def frame(self) -> frames.Frame | None:
        """The planner's projection; None for a local frame without an origin."""
        return frame_of(self.crs, self.origin, self.region)

    def _check_frame(self, errors: list[ErrorItem]) -> bool:
        """Geographic rules; True when the region is unusable (later checks would mislead)."""
        r = self.region
        if self.crs == "EPSG:4326":
            if self.origin is not None:
                errors.append(
                    (
                        ("origin",),
                        "origin_geographic",
                        "origin places a local frame; an EPSG:4326 scenario has none",
                        list(self.origin),
                    )
                )
            bad = [
                (name, value)
                for name, value, lim in (
                    ("x_min", r.x_min, 180.0),
                    ("x_max", r.x_max, 180.0),
                    ("y_min", r.y_min, frames.MAX_ABS_LATITUDE),
                    ("y_max", r.y_max, frames.MAX_ABS_LATITUDE),
                )
                if abs(value) > lim
            ]
            for name, value in bad:
                errors.append(
                    (
                        ("region", name),
                        "out_of_range",
                        f"region.{name} = {value} is not a longitude in [-180, 180] or "
                        f"a latitude in [-{frames.MAX_ABS_LATITUDE:g}, "
                        f"{frames.MAX_ABS_LATITUDE:g}]",
                        value,
                    )
                )
            if bad:
                return True
            if isinstance(self.field, LinearField | GridField):
                errors.append(
                    (
                        ("field",),
                        "field_frame",
                        f"a {self.field.kind} field is defined in local metres; with "
                        '"crs": "EPSG:4326" use a uniform or a dataset field',
                        self.field.kind,
                    )
                )
        elif isinstance(self.field, DatasetField) and self.origin is None:
            errors.append(
                (
                    ("field",),
                    "dataset_frame",
                    'a dataset field needs a place on the Earth: "crs": "EPSG:4326" or an "origin"',
                    None,
                )
            )
        frame = self.frame
        if frame is None:
            return False
        x0, y0, x1, y1 = metric_bounds(self.crs, r)
        reach = max(math.hypot(x, y) for x in (x0, x1) for y in (y0, y1))
        if reach > frames.MAX_GEO_RADIUS_M:
            errors.append(
                (
                    ("region",),
                    "region_too_large",
                    f"the region reaches {reach / 1000:.0f} km from its centre; a "
                    "geographic region must lie within "
                    f"{frames.MAX_GEO_RADIUS_M / 1000:.0f} km of it",
                    None,
                )
            )
            return True
        return False

    def _check_capabilities(self, errors: list[ErrorItem]) -> None:
        available = {v.capability for v in self.vehicles}
        for i, target in enumerate(self.targets):
            for j, cap in enumerate(target.demands):
                if cap not in available:
                    errors.append(
                        (
                            ("targets", i, "demands", j),
                            "missing_capability",
                            f"target {target.id!r} demands capability {cap!r}, "
                            "which no vehicle has",
                            cap,
                        )
                    )

    def _check_planning_inputs(self, errors: list[ErrorItem]) -> None:
        if self.field is None:
            errors.append(
                (("field",), "missing", "field is required when no cost_matrix is given", None)
            )
        r = self.region
        x0, y0, x1, y1 = metric_bounds(self.crs, r)
        ny, nx = limits.grid_shape(x1 - x0, y1 - y0, self.grid.cell_size)
        cells = ny * nx
        if cells > limits.MAX_CELLS:
            errors.append(
                (
                    ("grid", "cell_size"),
                    "too_many_cells",
                    f"{cells} cells exceed the limit of {limits.MAX_CELLS}; use a larger cell_size",
                    self.grid.cell_size,
                )
            )
        crossings = self._row_crossings()
        if cells <= limits.MAX_CELLS and crossings > limits.MAX_POLYGON_ROW_CROSSINGS:
            errors.append(
                (
                    ("obstacles",),
                    "too_many_row_crossings",
                    f"polygon edges cross {crossings:.0f} cell rows (sum of |dy| / cell_size + 1 "
                    f"over every edge), more than the limit of "
                    f"{limits.MAX_POLYGON_ROW_CROSSINGS}; use fewer or simpler polygons or a "
                    "larger cell_size",
                    len(self.obstacles),
                )
            )
        groups: tuple[tuple[str, Sequence[Target | Vehicle]], ...] = (
            ("targets", self.targets),
            ("vehicles", self.vehicles),
        )
        for kind, items in groups:
            for i, item in enumerate(items):
                if not r.contains(item.position):
                    errors.append(
                        (
                            (kind, i, "position"),
                            "outside_region",
                            f"{kind[:-1]} {item.id!r} at {list(item.position)} "
                            "is outside the region",
                            list(item.position),
                        )
                    )
        for i, vehicle in enumerate(self.vehicles):
            if vehicle.end is not None and not r.contains(vehicle.end):
                errors.append(
                    (
                        ("vehicles", i, "end"),
                        "outside_region",
                        f"vehicle {vehicle.id!r}'s end {list(vehicle.end)} is outside the region",
                        list(vehicle.end),
                    )
                )
        if isinstance(self.field, GridField):
            x0, y0, x1, y1 = self.field.extent
            # The planner samples the current anywhere in the region (cell centres, move
            # midpoints, the exact positions), so the grid must cover all of it.
            if x0 > r.x_min or y0 > r.y_min or x1 < r.x_max or y1 < r.y_max:
                errors.append(
                    (
                        ("field",),
                        "field_coverage",
                        f"grid field covers [{x0}, {x1}] x [{y0}, {y1}] but the region is "
                        f"[{r.x_min}, {r.x_max}] x [{r.y_min}, {r.y_max}]",
                        None,
                    )
                )

    def _row_crossings(self) -> float:
        """Sum over every polygon edge of |dy| / cell_size + 1 (see the limit's reason)."""
        total = 0.0
        for obstacle in self.obstacles:
            if isinstance(obstacle, PolygonObstacle):
                ys = [p[1] for p in obstacle.vertices]
                rise = sum(abs(b - a) for a, b in zip(ys, ys[1:] + ys[:1], strict=True))
                total += rise / self.grid.cell_size + len(ys)
        return total

    def _check_cost_matrix(self, errors: list[ErrorItem]) -> None:
        assert self.cost_matrix is not None
        expected = {t.id for t in self.targets} | {v.id for v in self.vehicles}
        ends = {end_node(v) for v in self.vehicles if v.end is not None}
        for node in sorted(ends & expected):
            errors.append(
                (
                    ("cost_matrix", "nodes"),
                    "ambiguous_node",
                    f"{node!r} names both a target or vehicle and a recovery point",
                    node,
                )
            )
        expected |= ends
        given = set(self.cost_matrix.nodes)
        missing = sorted(expected - given)
        extra = sorted(given - expected)
        if missing:
            errors.append(
                (
                    ("cost_matrix", "nodes"),
                    "missing_node",
                    f"cost_matrix.nodes lacks {missing}",
                    missing,
                )
            )
        if extra:
            errors.append(
                (
                    ("cost_matrix", "nodes"),
                    "unknown_node",
                    f"cost_matrix.nodes has unknown ids {extra}",
                    extra,
                )
            )


def start_time_text(start: datetime | None) -> str | None:
    """``start_time`` as the results write it: RFC 3339 in UTC with a ``Z``, or None."""
    if start is None:
        return None
    return start.astimezone(UTC).isoformat().replace("+00:00", "Z")


def instant_after(start: datetime, seconds: float | None) -> str | None:
    """The RFC 3339 UTC instant ``seconds`` after ``start`` (``eta_utc``); None for None."""
    if seconds is None or not math.isfinite(seconds):
        return None
    return start_time_text(start + timedelta(seconds=float(seconds)))
