"""The pure assignment problem of a mission, and why a target it cannot reach is unreachable."""

from __future__ import annotations

import numpy as np
from driftfleet.workers import assignment, planning
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.errors import UnreachableError
from driftfleet.workers.mission import Mission


def problem_of(
    mission: Mission,
    times: np.ndarray,
    end_times: np.ndarray | None = None,
    objective: Objective = "total_time",
    in_time: assignment.LegFunctions | None = None,
) -> assignment.Problem:
    """The assignment problem of ``mission`` with its travel times (and the legs to the
    recovery points, when any); in a time-varying current ``in_time`` holds the legs'
    travel-time functions and ``times`` / ``end_times`` their lower envelopes."""
    return assignment.Problem(
        times=times,
        target_ids=mission.target_ids,
        vehicle_ids=mission.vehicle_ids,
        demands=mission.demands,
        capabilities=mission.capabilities,
        profiles=mission.profiles,
        vehicle_positions=mission.vehicles,
        communication_range=mission.communication_range,
        service=mission.service,
        endurance=mission.endurance,
        earliest=mission.earliest,
        latest=mission.latest,
        prize=mission.prize,
        release=mission.release,
        end_times=np.zeros((mission.m, mission.n)) if end_times is None else end_times,
        objective=objective,
        in_time=in_time,
    )


def explain_unreachable(mission: Mission, exc: UnreachableError) -> UnreachableError:
    """Say why a planned target is unreachable: walled off by obstacles from every vehicle of
    the capability, or (in the same open water) against a current faster than the vehicle."""
    path = exc.path
    spec = mission.spec
    if spec is None or len(path) < 4 or path[0] != "targets":
        return exc
    j = int(path[1])
    capability = mission.demands[j][int(path[3])]
    capable = [k for k, c in enumerate(mission.capabilities) if c == capability]
    grid = planning.rasterise(spec)
    if not planning.same_water(grid, mission.targets[j], mission.vehicles[capable]):
        why = "obstacles wall it off from every such vehicle"
    elif spec.planner == "stencil":
        why = (
            f"open water connects them, but against the current none of the stencil's "
            f"{spec.stencil} move directions makes way there (the default "
            f"'anyangle' planner steers any course)"
        )
    else:
        why = (
            "the current is faster than the vehicle on every way there: open water "
            "connects them, but no course through it can make way against the current"
        )
    return UnreachableError(f"{exc.message}: {why}", path)
