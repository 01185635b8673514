"""The scenario: region, grid, current field, obstacles, targets, vehicles (contract section 2).

Units are metres, seconds and m/s in a local east/north frame (x east, y north). Every number
must be finite; every size is capped by a constant of `schemas.limits`, so the OpenAPI document
states the limits. Cross-field rules (ids unique, positions inside the region, capabilities
available, grid fields rectangular and covering the region, cost matrices complete) are checked
here too and reported with the exact path of the culprit, e.g. ``scenario.targets.3.position``.
Rules that need the planner (a position inside an obstacle cell, a demand nobody can reach) are
checked by the job layer and reported with the same kind of path.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import Field, Strict, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from driftfleet.schemas import limits
from driftfleet_client.models import Model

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
    stencil: Literal[8, 16, 32] = Field(
        16, description="Move directions per cell: 8 (the paper's Fig. 1), 16 or 32"
    )


class UniformField(Model):
    kind: Literal["uniform"] = "uniform"
    velocity: Velocity


Gradient = Annotated[float, Strict(), Field(ge=-1e3, le=1e3)]


class LinearField(Model):
    """v_c(x, y) = gradient @ [x, y] + offset; the paper's field is this with
    gradient [[3e-4, 2e-4], [-2e-4, 3e-4]] and offset 0."""

    kind: Literal["linear"] = "linear"
    gradient: tuple[tuple[Gradient, Gradient], tuple[Gradient, Gradient]] = Field(
        description="[[du/dx, du/dy], [dv/dx, dv/dy]] in 1/s"
    )
    offset: Velocity = (0.0, 0.0)


FieldRow = Annotated[
    list[Annotated[float, Strict(), Field(ge=-limits.MAX_CURRENT, le=limits.MAX_CURRENT)]],
    Field(min_length=2, max_length=limits.MAX_FIELD_NODES_PER_AXIS),
]
FieldArray = Annotated[
    list[FieldRow], Field(min_length=2, max_length=limits.MAX_FIELD_NODES_PER_AXIS)
]


class GridField(Model):
    """Sampled current: u[j][i], v[j][i] at (origin_x + i*spacing, origin_y + j*spacing),
    interpolated bilinearly. It must cover the whole region: outside it is an error, not zero."""

    kind: Literal["grid"] = "grid"
    origin: Point = (0.0, 0.0)
    spacing: Real = Field(gt=0, le=1e6)
    u: FieldArray
    v: FieldArray

    @model_validator(mode="after")
    def _rectangular(self) -> GridField:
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

    @property
    def extent(self) -> tuple[float, float, float, float]:
        ny, nx = len(self.u), len(self.u[0])
        x0, y0 = self.origin
        return x0, y0, x0 + (nx - 1) * self.spacing, y0 + (ny - 1) * self.spacing


CurrentField = Annotated[
    UniformField | LinearField | GridField, Field(discriminator="kind")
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


Obstacle = Annotated[RectangleObstacle | PolygonObstacle, Field(discriminator="kind")]


class Target(Model):
    id: Identifier
    position: Point
    demands: list[Identifier] = Field(
        min_length=1,
        max_length=limits.MAX_DEMANDS_PER_TARGET,
        description="Capabilities that must each visit this target once",
    )


class Vehicle(Model):
    id: Identifier
    position: Point
    capability: Identifier
    speed: Real = Field(1.0, gt=0, le=limits.MAX_SPEED, description="Speed through water, m/s")


TimeEntry = Annotated[float, Strict(), Field(ge=0, le=limits.MAX_TIME)] | None


class CostMatrix(Model):
    """Travel times given by the caller; null marks an unreachable pair."""

    nodes: list[Identifier] = Field(
        min_length=2,
        max_length=limits.MAX_TARGETS + limits.MAX_VEHICLES,
        description="Every target id and every vehicle id, each once",
    )
    times: list[
        Annotated[list[TimeEntry], Field(max_length=limits.MAX_TARGETS + limits.MAX_VEHICLES)]
    ] = Field(max_length=limits.MAX_TARGETS + limits.MAX_VEHICLES, description="times[i][j], s")

    @model_validator(mode="after")
    def _square(self) -> CostMatrix:
        n = len(self.nodes)
        errors: list[ErrorItem] = []
        if len(self.times) != n:
            errors.append(
                (("times",), "matrix_shape", f"times has {len(self.times)} rows, nodes has {n}",
                 len(self.times))
            )
        for i, row in enumerate(self.times):
            if len(row) != n:
                errors.append(
                    (("times", i), "matrix_shape", f"row {i} has {len(row)} entries, expected {n}",
                     len(row))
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


class PlanningInputs(Model):
    """Exactly what determines a stencil graph: the part of a scenario a fan-out chunk needs."""

    region: Region
    grid: GridSpec
    field: CurrentField
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=limits.MAX_OBSTACLES)


class Scenario(Model):
    name: str | None = Field(None, max_length=limits.MAX_NAME_LENGTH)
    region: Region = Region()
    grid: GridSpec = GridSpec()
    field: CurrentField | None = Field(
        None, description="Required unless cost_matrix is given"
    )
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=limits.MAX_OBSTACLES)
    targets: list[Target] = Field(min_length=1, max_length=limits.MAX_TARGETS)
    vehicles: list[Vehicle] = Field(min_length=1, max_length=limits.MAX_VEHICLES)
    communication_range: Real | None = Field(
        None, gt=0, le=1e9, description="Metres; null means every vehicle hears every other"
    )
    cost_matrix: CostMatrix | None = None

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        errors: list[ErrorItem] = []
        self._check_ids(errors)
        self._check_capabilities(errors)
        if self.cost_matrix is None:
            self._check_planning_inputs(errors)
        else:
            self._check_cost_matrix(errors)
        raise_at(errors, "Scenario")
        return self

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
                        ((kind, i, "id"), "duplicate_id",
                         f"id {item.id!r} is already used by {seen[item.id]}", item.id)
                    )
                else:
                    seen[item.id] = f"{kind}[{i}]"
        for i, target in enumerate(self.targets):
            if len(set(target.demands)) != len(target.demands):
                errors.append(
                    (("targets", i, "demands"), "duplicate_demand",
                     f"target {target.id!r} demands a capability twice", target.demands)
                )

    def _check_capabilities(self, errors: list[ErrorItem]) -> None:
        available = {v.capability for v in self.vehicles}
        for i, target in enumerate(self.targets):
            for j, cap in enumerate(target.demands):
                if cap not in available:
                    errors.append(
                        (("targets", i, "demands", j), "missing_capability",
                         f"target {target.id!r} demands capability {cap!r}, which no vehicle has",
                         cap)
                    )

    def _check_planning_inputs(self, errors: list[ErrorItem]) -> None:
        if self.field is None:
            errors.append(
                (("field",), "missing", "field is required when no cost_matrix is given", None)
            )
        r = self.region
        cells = math.ceil((r.x_max - r.x_min) / self.grid.cell_size) * math.ceil(
            (r.y_max - r.y_min) / self.grid.cell_size
        )
        if cells > limits.MAX_CELLS:
            errors.append(
                (("grid", "cell_size"), "too_many_cells",
                 f"{cells} cells exceed the limit of {limits.MAX_CELLS}; use a larger cell_size",
                 self.grid.cell_size)
            )
        groups: tuple[tuple[str, Sequence[Target | Vehicle]], ...] = (
            ("targets", self.targets),
            ("vehicles", self.vehicles),
        )
        for kind, items in groups:
            for i, item in enumerate(items):
                if not r.contains(item.position):
                    errors.append(
                        ((kind, i, "position"), "outside_region",
                         f"{kind[:-1]} {item.id!r} at {list(item.position)} is outside the region",
                         list(item.position))
                    )
        if isinstance(self.field, GridField):
            x0, y0, x1, y1 = self.field.extent
            # The planner samples the current anywhere in the region (cell centres, move
            # midpoints, the exact positions), so the grid must cover all of it.
            if x0 > r.x_min or y0 > r.y_min or x1 < r.x_max or y1 < r.y_max:
                errors.append(
                    (("field",), "field_coverage",
                     f"grid field covers [{x0}, {x1}] x [{y0}, {y1}] but the region is "
                     f"[{r.x_min}, {r.x_max}] x [{r.y_min}, {r.y_max}]",
                     None)
                )

    def _check_cost_matrix(self, errors: list[ErrorItem]) -> None:
        assert self.cost_matrix is not None
        expected = {t.id for t in self.targets} | {v.id for v in self.vehicles}
        given = set(self.cost_matrix.nodes)
        missing = sorted(expected - given)
        extra = sorted(given - expected)
        if missing:
            errors.append(
                (("cost_matrix", "nodes"), "missing_node",
                 f"cost_matrix.nodes lacks {missing}", missing)
            )
        if extra:
            errors.append(
                (("cost_matrix", "nodes"), "unknown_node",
                 f"cost_matrix.nodes has unknown ids {extra}", extra)
            )
