"""Compile (or load from numba's cache) the planners' kernels ahead of the first job."""

from __future__ import annotations

import numpy as np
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


def warm_up() -> None:
    """Load (or, with an empty cache, compile) the any-angle planner's numba kernels now, on a
    tiny raster, so that processes forked afterwards (RQ work-horses) inherit them instead of
    each paying about a second at its first field."""
    spec = PlanningSpec(
        Region(0.0, 0.0, 60.0, 60.0), 10.0, 16, LinearField(((1e-3, 0.0), (0.0, 1e-3)), (0.1, 0.0))
    )
    planner = build_planner(spec, 1.0)
    fields = target_fields(planner, np.array([[5.0, 5.0]]))
    times_from(planner, fields, np.array([[55.0, 55.0]]))
    route(planner, fields, 0, np.array([55.0, 55.0]))
    assert isinstance(planner, AnyAngleGrid)
    out = origin_fields(planner, np.array([[55.0, 55.0]]))
    times_to(planner, out, np.array([[5.0, 5.0]]))
    route_from(planner, out, 0, np.array([5.0, 5.0]))
