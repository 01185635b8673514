"""Job requests and job status (contract section 2, HTTP)."""

from __future__ import annotations

from typing import Annotated

from driftfleet.schemas.scenario import ErrorItem, Scenario, raise_at
from driftfleet_client.models import (
    ALGORITHMS,
    FINISHED_STATES,
    OBJECTIVES,
    Algorithm,
    ErrorInfo,
    ErrorResponse,
    Health,
    JobAccepted,
    JobLinks,
    JobList,
    JobState,
    JobStatus,
    Model,
    Objective,
    ResultFormat,
    ValidationIssue,
)
from pydantic import Field, Strict, StrictBool, StrictInt, model_validator

from driftfleet import limits

OptionValue = (
    StrictBool
    | Annotated[StrictInt, Field(ge=-(10**9), le=10**9)]
    | Annotated[float, Strict(), Field(ge=-1e9, le=1e9)]
)


UNCONSTRAINED_ONLY = ("ga",)
"""Algorithms that honour no mission constraint (endurance, end, service_time, makespan);
the same list as ``workers.assignment.UNCONSTRAINED_ONLY`` (a test checks), kept here so the
API refuses such a job with a 422 before queueing it."""


def constraints_used(scenario: Scenario) -> list[str]:
    """The mission constraints ``scenario`` sets, each with the path of a first example."""
    used = []
    for name, items, kind in (
        ("endurance", scenario.vehicles, "vehicles"),
        ("end", scenario.vehicles, "vehicles"),
        ("service_time", scenario.targets, "targets"),
    ):
        for i, item in enumerate(items):
            if getattr(item, name):  # None and 0 mean "not set"
                used.append(f"{name} (scenario.{kind}.{i}.{name})")
                break
    return used


class JobRequest(Model):
    scenario: Scenario
    algorithm: Algorithm = "dtaa"
    objective: Objective = Field(
        "total_time",
        description="What to minimise: total_time (eq. 2: travel plus service time, summed "
        "over the routes) or makespan (the latest route finish). ga supports only total_time "
        "without mission constraints",
    )
    seed: StrictInt = Field(0, ge=0, le=limits.MAX_SEED)
    options: dict[str, OptionValue] = Field(
        default_factory=dict,
        max_length=limits.MAX_OPTIONS,
        description="Algorithm parameters, e.g. ga: population, generations, crossover, "
        "mutation; hgs: time_limit (s), warm_start",
    )

    @model_validator(mode="after")
    def _supported(self) -> JobRequest:
        # Refuse here, not in the worker: the caller gets a 422 at once, pointing at the
        # algorithm (or the objective) that cannot be honoured.
        if self.algorithm not in UNCONSTRAINED_ONLY:
            return self
        errors: list[ErrorItem] = []
        used = constraints_used(self.scenario)
        if used:
            errors.append(
                (
                    ("algorithm",),
                    "unsupported_constraint",
                    f"{self.algorithm} does not support mission constraints; the scenario sets "
                    f"{', '.join(used)} (use dtaa, greedy, exact or hgs)",
                    self.algorithm,
                )
            )
        if self.objective != "total_time":
            errors.append(
                (
                    ("objective",),
                    "unsupported_objective",
                    f"{self.algorithm} does not support the objective {self.objective} (use "
                    "dtaa, greedy, exact or hgs)",
                    self.objective,
                )
            )
        raise_at(errors, "JobRequest")
        return self


__all__ = [
    "ALGORITHMS",
    "FINISHED_STATES",
    "OBJECTIVES",
    "UNCONSTRAINED_ONLY",
    "Algorithm",
    "ErrorInfo",
    "ErrorResponse",
    "Health",
    "JobAccepted",
    "JobLinks",
    "JobList",
    "JobRequest",
    "JobState",
    "JobStatus",
    "Objective",
    "OptionValue",
    "ResultFormat",
    "ValidationIssue",
    "constraints_used",
]
