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

UNITS = "metres and seconds in a local east/north frame (x east, y north)"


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


class JobStatus(Model):
    id: str
    status: JobState
    progress: float = Field(ge=0.0, le=1.0)
    error: ErrorInfo | None = None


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
    fields_replanned: int = Field(
        0, ge=0, description="Fields a streaming job planned again for its legs' geometry"
    )
    cache_bytes: int = Field(0, ge=0, description="Size of this job's cache entries (no graphs)")


class Summary(Model):
    model_config = ConfigDict(extra="allow", allow_inf_nan=False, frozen=True)
    algorithm: Algorithm
    seed: int
    objective: float = Field(description="Total travel time, eq. (2), s")
    lower_bound: float = Field(description="Certified: never above the true optimum")
    q: float | None = Field(description="objective / lower_bound; null when the bound is 0")
    paper_lower_bound: float = Field(description="Extended Prim, Algorithm 1 of the paper")
    paper_q: float | None = Field(
        description="objective / paper_lower_bound, eq. (16); null when that bound is 0"
    )
    routes: dict[str, list[str]] = Field(description="Ordered targets per vehicle")
    runtime_s: Runtime
    iterations: int | None = None
    rounds: int | None = Field(None, description="DTAA synchronous communication rounds")
    messages: int | None = Field(None, description="DTAA messages sent")
    units: str = UNITS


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
