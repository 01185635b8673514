"""Job requests and job status (contract section 2, HTTP)."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Literal

from pydantic import Field, Strict, StrictBool, StrictInt

from schemas import limits
from schemas.scenario import Model, Scenario

Algorithm = Literal["dtaa", "ga", "greedy", "exact", "hgs"]
OptionValue = (
    StrictBool
    | Annotated[StrictInt, Field(ge=-(10**9), le=10**9)]
    | Annotated[float, Strict(), Field(ge=-1e9, le=1e9)]
)


class JobState(StrEnum):
    queued = "queued"
    running = "running"
    succeeded = "succeeded"
    failed = "failed"


class JobRequest(Model):
    scenario: Scenario
    algorithm: Algorithm = "dtaa"
    seed: StrictInt = Field(0, ge=0, le=limits.MAX_SEED)
    options: dict[str, OptionValue] = Field(
        default_factory=dict,
        max_length=limits.MAX_OPTIONS,
        description="Algorithm parameters, e.g. ga: population, generations, crossover, "
        "mutation; hgs: time_limit (s), warm_start",
    )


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
