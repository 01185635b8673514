"""Response models of the driftfleet API: job status, errors, health and the route GeoJSON.

These are the server's own response models (``driftfleet.schemas`` re-exports them), so the
SDK and the service cannot drift apart; a test also checks them against the served OpenAPI
document. They need pydantic only.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

ALGORITHMS = ("dtaa", "ga", "greedy", "exact", "hgs")
"""Every task-assignment algorithm the service knows (the one list; the CLI offers these)."""
Algorithm = Literal["dtaa", "ga", "greedy", "exact", "hgs"]
OBJECTIVES = ("total_time", "makespan")
"""What the assignment minimises: the summed route durations (travel plus service, eq. 2) or
the latest route finish."""
Objective = Literal["total_time", "makespan"]

UNITS = "metres and seconds in a local east/north frame (x east, y north)"
GEO_UNITS = "WGS 84 [lon, lat] degrees (RFC 7946); times in seconds, speeds in m/s"


class Model(BaseModel):
    """Base of every wire model: unknown fields and non-finite numbers are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class JobState(StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"


class ErrorInfo(Model):
    code: str = Field(description="Machine-readable reason, e.g. unreachable, timeout")
    message: str
    path: list[str | int] = Field(
        default_factory=list, description="Where in the request the culprit is"
    )


class JobAccepted(Model):
    id: str
    status: JobState


class JobLinks(Model):
    result: str = Field(description="The routes: GET for GeoJSON, ?format=summary for the summary")
    map: str = Field(description="An HTML map of the result (self-contained, works offline)")


class JobStatus(Model):
    id: str
    status: JobState
    progress: float = Field(ge=0.0, le=1.0)
    error: ErrorInfo | None = None
    links: JobLinks | None = Field(None, description="Where this job's result and map are")


class Health(Model):
    status: Literal["ok", "degraded"]
    queue: Literal["rq", "embedded"]
    redis: Literal["ok", "unreachable", "not_configured"]
    version: str


class Runtime(Model):
    model_config = ConfigDict(extra="allow", allow_inf_nan=False, frozen=True)
    cost_matrix: float = Field(ge=0, description="Path planning, s (0 when cached or given)")
    assignment: float = Field(ge=0, description="Task assignment, s")
    cache_hit: bool = Field(False, description="No path planning ran: every field was cached")
    fields_computed: int = Field(0, ge=0, description="Time-to-go fields planned in this job")
    fields_reused: int = Field(0, ge=0, description="Time-to-go fields taken from the cache")


class Summary(Model):
    model_config = ConfigDict(extra="allow", allow_inf_nan=False, frozen=True)
    algorithm: Algorithm
    seed: int
    objective: float = Field(
        description="Value of the chosen objective, s: total time (eq. 2 plus service "
        "time) or makespan"
    )
    objective_kind: Objective = Field("total_time", description="The objective minimised")
    total_time: float | None = Field(
        None, description="Summed route durations (travel, service, final legs), s"
    )
    makespan: float | None = Field(None, description="Longest route duration, s")
    lower_bound: float = Field(
        description="Certified bound of the chosen objective: never above the true optimum"
    )
    q: float | None = Field(description="objective / lower_bound; null when the bound is 0")
    paper_lower_bound: float = Field(description="Extended Prim, Algorithm 1 of the paper")
    paper_q: float | None = Field(
        description="objective / paper_lower_bound, eq. (16); null when that bound is 0 or "
        "the objective is the makespan"
    )
    routes: dict[str, list[str]] = Field(description="Ordered targets per vehicle")
    runtime_s: Runtime
    iterations: int | None = None
    rounds: int | None = Field(None, description="DTAA synchronous communication rounds")
    messages: int | None = Field(None, description="DTAA messages sent")
    units: str = UNITS
    crs: Literal["local", "EPSG:4326"] = Field(
        "local", description='"EPSG:4326" when coordinates are WGS 84 [lon, lat], else "local"'
    )


class DatasetInfo(Model):
    """A current dataset as ``POST /v1/datasets`` stored it."""

    id: str = Field(description="SHA-256 of the file's bytes: identical files share an id")
    u: str = Field(description="Eastward velocity variable used by default")
    v: str = Field(description="Northward velocity variable used by default")
    bounds: tuple[float, float, float, float] = Field(
        description="[lon_min, lat_min, lon_max, lat_max] of the grid nodes"
    )
    shape: tuple[int, int] = Field(description="[ny, nx]")
    times: list[str] = Field(description="ISO 8601 instants of the time axis (empty: none)")
    depths: list[float] = Field(description="Depths of the depth axis, metres (empty: none)")
    bytes: int = Field(ge=0, description="Size of the file")


class Geometry(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False)
    type: Literal["LineString", "Point"]
    coordinates: Any


class Feature(BaseModel):
    model_config = ConfigDict(allow_inf_nan=False)
    type: Literal["Feature"] = "Feature"
    id: str | None = None
    geometry: Geometry
    properties: dict[str, Any]


class FeatureCollection(BaseModel):
    """Routes as LineStrings (one per vehicle) and targets as Points; the summary rides along
    as the foreign member ``summary`` (RFC 7946 section 6.1)."""

    model_config = ConfigDict(allow_inf_nan=False)
    type: Literal["FeatureCollection"] = "FeatureCollection"
    features: list[Feature]
    summary: Summary
