"""Wire models: the contract of DESIGN.md section 2. Imports nothing else of driftfleet."""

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

__all__ = [
    "CostMatrix",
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
