"""A whole job: request -> mission (converted once) -> cost matrix -> assignment -> result."""

from __future__ import annotations

from typing import Any

from driftfleet.schemas.jobs import JobRequest
from driftfleet.workers import assignment
from driftfleet.workers.errors import InvalidInputError, UnreachableError, issues_message
from driftfleet.workers.outputs import scenario_layers
from driftfleet.workers.pipeline.context import COST_MATRIX_SHARE, Context, PlanStats
from driftfleet.workers.pipeline.convert import mission_of
from driftfleet.workers.pipeline.end_legs import plan_ends
from driftfleet.workers.pipeline.matrix import plan
from driftfleet.workers.pipeline.problem import explain_unreachable, problem_of
from driftfleet.workers.pipeline.result import collection, summary
from driftfleet.workers.pipeline.route_legs import route_legs
from pydantic import ValidationError


def solve_request(request: JobRequest, ctx: Context | None = None) -> dict[str, Any]:
    """Run a whole job and return the contract's FeatureCollection (summary included)."""
    ctx = ctx or Context()
    mission = mission_of(request.scenario, ctx.datasets)
    stats = PlanStats()
    times, planned = plan(mission, ctx, stats)
    ends = plan_ends(mission, ctx, stats, planned)
    problem = problem_of(mission, times, ends.times, request.objective)

    def assignment_progress(fraction: float) -> None:
        ctx.report(COST_MATRIX_SHARE + (1 - COST_MATRIX_SHARE) * fraction)

    try:
        solution = assignment.solve(
            problem,
            request.algorithm,
            seed=request.seed,
            options=dict(request.options),
            progress=assignment_progress,
        )
    except UnreachableError as exc:
        raise explain_unreachable(mission, exc) from None
    legs = route_legs(mission, solution, times, planned, stats, ctx, ends)
    summary_ = summary(mission, problem, solution, stats, bool(planned))
    ctx.progress(1.0)
    result = collection(mission, legs, solution.routes, summary_)
    return scenario_layers.complete(result, request.scenario, ctx.datasets)


def invalid_input(exc: ValidationError) -> InvalidInputError:
    """A pydantic error as the domain's InvalidInputError: the first culprit's path, and a
    message naming up to ten of them."""
    errors: list[dict[str, object]] = [
        {"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]}
        for e in exc.errors(include_url=False)
    ]
    path = tuple(exc.errors()[0]["loc"]) if errors else ()
    return InvalidInputError(issues_message(errors), path, errors)
