"""Wire models: the contract (docs/scenario.md, docs/api.md). Imports only
driftfleet.limits and the SDK's response models (driftfleet_client.models), which it re-exports."""

from driftfleet.schemas.jobs import (
    ErrorInfo,
    ErrorResponse,
    Health,
    JobAccepted,
    JobList,
    JobRequest,
    JobState,
    JobStatus,
)
from driftfleet.schemas.result import Feature, FeatureCollection, Runtime, Summary
from driftfleet.schemas.scenario import CostMatrix, Scenario, Target, Vehicle
from driftfleet_client.models import ErrorCode

__all__ = [
    "CostMatrix",
    "ErrorCode",
    "ErrorInfo",
    "ErrorResponse",
    "Feature",
    "FeatureCollection",
    "Health",
    "JobAccepted",
    "JobList",
    "JobRequest",
    "JobState",
    "JobStatus",
    "Runtime",
    "Scenario",
    "Summary",
    "Target",
    "Vehicle",
]
