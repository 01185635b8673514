"""The solve pipeline: scenario -> mission (converted once) -> cost matrix -> assignment ->
result.

- `convert`: the one conversion of a validated scenario into a frozen `Mission`.
- `context`: where a job runs (cache store, progress, deadline, fan-out) and its `PlanStats`.
- `cache`: the content-addressed store of fields, matrix lines, legs and graphs.
- `graphs`: the planner's graph, one per process, then the store.
- `batches`: planning one batch of fields into lines, fields or legs (here or on a helper).
- `matrix`: the cost matrix per speed profile.
- `end_legs`: the legs into the recovery points.
- `route_legs`: each route's legs as polylines.
- `problem`: the assignment problem, and why a target is unreachable.
- `result`: the summary and the FeatureCollection.
- `solve`: the whole job.
"""

from driftfleet.workers.pipeline.context import Context, Fanout, PlanStats
from driftfleet.workers.pipeline.convert import mission_of
from driftfleet.workers.pipeline.solve import invalid_input, solve_request

__all__ = ["Context", "Fanout", "PlanStats", "invalid_input", "mission_of", "solve_request"]
