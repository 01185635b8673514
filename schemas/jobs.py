"""Job requests and job status (contract section 2, HTTP)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, Strict, StrictBool, StrictInt

from driftfleet.schemas import limits
from driftfleet.schemas.scenario import Model, Scenario
from driftfleet_client.models import (
    ALGORITHMS,
    FINISHED_STATES,
    Algorithm,
    ErrorInfo,
    ErrorResponse,
    Health,
    JobAccepted,
    JobList,
    JobState,
    JobStatus,
    ResultFormat,
    ValidationIssue,
)

OptionValue = (
    StrictBool
    | Annotated[StrictInt, Field(ge=-(10**9), le=10**9)]
    | Annotated[float, Strict(), Field(ge=-1e9, le=1e9)]
)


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


__all__ = [
    "ALGORITHMS",
    "FINISHED_STATES",
    "Algorithm",
    "ErrorInfo",
    "ErrorResponse",
    "Health",
    "JobAccepted",
    "JobList",
    "JobRequest",
    "JobState",
    "JobStatus",
    "OptionValue",
    "ResultFormat",
    "ValidationIssue",
]
