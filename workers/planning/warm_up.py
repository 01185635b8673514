"""Compile (or load from numba's cache) every kernel a job can use, ahead of the first job.

The numba kernels are the any-angle planner's (the stencil planner runs scipy's Dijkstra):
the searches of both directions (``_fields``: time-to-go and forward fields), the refined
legs of the matrix in both directions (``_legs``) and of the routes (``_chain``, which
``_legs`` runs for every leg). Each is compiled for the one signature the planner calls it
with (every argument is normalised: C-contiguous, read-only, fixed dtypes), whatever the
field kind, planner options or thread count, so one tiny job of each kind covers every job.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from driftfleet.workers.planning import anyangle
from driftfleet.workers.planning.anyangle import AnyAngleGrid
from driftfleet.workers.planning.fields import LinearField
from driftfleet.workers.planning.grid import PlanningSpec, Region
from driftfleet.workers.planning.planner import (
    build_planner,
    origin_fields,
    target_fields,
    times_from,
    times_to,
)
from driftfleet.workers.planning.routes import route, route_from

KERNELS = ("_fields", "_legs", "_chain")
"""The kernels called from Python (their callees are compiled into them)."""


def kernels() -> dict[str, Any]:
    """The numba dispatchers of `KERNELS`, by name."""
    return {name: getattr(anyangle, name) for name in KERNELS}


def cached() -> bool:
    """Whether numba's cache holds an index for every kernel (then the first job loads them,
    in about a second, instead of compiling them). False when it cannot tell."""
    try:
        return all(
            os.path.exists(k._cache._cache_file._index_path)  # numba internals
            for k in kernels().values()
        )
    except AttributeError:
        return False


def _counts() -> dict[str, tuple[int, int]]:
    out = {}
    for name, k in kernels().items():
        stats = k.stats
        out[name] = (sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
    return out


def warm_up() -> dict[str, str]:
    """Load (or, with an empty cache, compile) every kernel now, on a tiny raster, so that
    the first job (or every RQ work-horse forked afterwards) starts with them in memory.

    Returns
    -------
    dict
        Per kernel: ``"compiled"`` (and saved in the cache), ``"loaded"`` (from the cache)
        or ``"in memory"`` (this process had it already).
    """
    before = _counts()
    spec = PlanningSpec(
        Region(0.0, 0.0, 60.0, 60.0), 10.0, 16, LinearField(((1e-3, 0.0), (0.0, 1e-3)), (0.1, 0.0))
    )
    planner = build_planner(spec, 1.0)
    assert isinstance(planner, AnyAngleGrid)
    fields = target_fields(planner, np.array([[5.0, 5.0]]))
    times_from(planner, fields, np.array([[55.0, 55.0]]))
    route(planner, fields, 0, np.array([55.0, 55.0]))
    out = origin_fields(planner, np.array([[55.0, 55.0]]))
    times_to(planner, out, np.array([[5.0, 5.0]]))
    route_from(planner, out, 0, np.array([5.0, 5.0]))
    after = _counts()
    report = {}
    for name in KERNELS:
        hits = after[name][0] - before[name][0]
        misses = after[name][1] - before[name][1]
        report[name] = "compiled" if misses else "loaded" if hits else "in memory"
    return report
