"""Every compiled kernel a job can use, loaded (or compiled into numba's cache) before the
first job: the any-angle planner's (`planning.warm_up`) and the lower bound's cut
separation (`assignment.rooted_flow`). Planning and assignment may not import each other,
so this layer above both lists them.

With an empty cache and an idle second core, the planner's kernels compile in two processes
(see `planning.warm_up`). The helper process also compiles the bound's kernel, between the
pieces the legs wait for and its searches, so it costs no extra wait, and a first solve
finds it in the cache when its bound runs.
"""

from __future__ import annotations

from driftfleet.workers.assignment import rooted_flow
from driftfleet.workers.planning import warm_up as planner


def _flow_counts() -> tuple[int, int]:
    stats = rooted_flow.rooted_flow.stats
    return sum(stats.cache_hits.values()), sum(stats.cache_misses.values())


def cached(time: bool = False) -> bool:
    """Whether numba's cache holds every kernel (then a job loads them in about a second);
    with ``time``, those of missions in time too."""
    return planner.cached(time) and planner.in_cache(rooted_flow.rooted_flow)


def warm_up(parallel: bool = True, time: bool = False) -> dict[str, str]:
    """Load or compile every kernel now (with ``time``, those of missions in time too); per
    kernel ``"compiled"``, ``"loaded"`` or ``"in memory"`` (as `planning.warm_up.warm_up`,
    whose kernels come first)."""
    flow_cached = planner.in_cache(rooted_flow.rooted_flow)
    hits, misses = _flow_counts()
    report = planner.warm_up(parallel, extra=rooted_flow.warm, time=time)
    rooted_flow.warm()
    after = _flow_counts()
    if after[1] > misses or (not flow_cached and after[0] > hits):
        report["rooted_flow"] = "compiled"  # here, or by the helper process into the cache
    elif after[0] > hits:
        report["rooted_flow"] = "loaded"
    else:
        report["rooted_flow"] = "in memory"
    return report
