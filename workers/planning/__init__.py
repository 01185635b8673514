"""Pure path planning in a drift field with obstacles (Bai et al. 2019, Section 3).

Field sampling, obstacle rasterising, two planners of time-to-go fields (the default any-angle
search, numba-compiled, and the stencil digraph with eq. (5)/(6) weights and scipy's
Dijkstra), the contract's cost matrix and route geometry. numpy, scipy and numba only.

Examples
--------
>>> import numpy as np
>>> from driftfleet.workers.planning import PlanningSpec, Region, UniformField, cost_matrix
>>> spec = PlanningSpec(Region(0, 0, 100, 100), 10.0, 16, UniformField((0.2, 0.0)))
>>> cm = cost_matrix(spec, np.array([[95.0, 55.0]]), np.array([[5.0, 55.0]]), [1.0])
>>> round(float(cm.times[0, 1, 0]), 3)  # 90 m downstream at 1.2 m/s
75.0
"""

from driftfleet.workers.planning.anyangle import AnyAngleGrid, build_anyangle
from driftfleet.workers.planning.cost_matrix import CostMatrix, cost_matrix
from driftfleet.workers.planning.fields import (
    Field,
    FrozenField,
    GridField,
    LinearField,
    TimeVaryingField,
    UniformField,
)
from driftfleet.workers.planning.graph import (
    StencilGraph,
    build_graph,
    graph_arrays,
    graph_from_arrays,
)
from driftfleet.workers.planning.grid import (
    MAX_CELLS,
    PLANNERS,
    CellGrid,
    PlanningSpec,
    Region,
    check_positions,
    rasterise,
    same_water,
)
from driftfleet.workers.planning.kinematics import heading, move_times, net_speed
from driftfleet.workers.planning.obstacles import CellMask, Obstacle, Polygon, Rectangle
from driftfleet.workers.planning.parallel import (
    get_threads,
    machine_threads,
    set_threads,
    using_threads,
)
from driftfleet.workers.planning.planner import (
    Planner,
    build_planner,
    origin_fields,
    target_fields,
    times_from,
    times_to,
)
from driftfleet.workers.planning.routes import Route, route, route_from, straight_route
from driftfleet.workers.planning.stencil import STENCILS, offsets
from driftfleet.workers.planning.time_to_go import TargetFields, concat_fields

__all__ = [
    "MAX_CELLS",
    "PLANNERS",
    "STENCILS",
    "AnyAngleGrid",
    "CellGrid",
    "CellMask",
    "CostMatrix",
    "Field",
    "FrozenField",
    "GridField",
    "LinearField",
    "Obstacle",
    "Planner",
    "PlanningSpec",
    "Polygon",
    "Rectangle",
    "Region",
    "Route",
    "StencilGraph",
    "TargetFields",
    "TimeVaryingField",
    "UniformField",
    "build_anyangle",
    "build_graph",
    "build_planner",
    "check_positions",
    "concat_fields",
    "cost_matrix",
    "get_threads",
    "graph_arrays",
    "graph_from_arrays",
    "heading",
    "machine_threads",
    "move_times",
    "net_speed",
    "offsets",
    "origin_fields",
    "rasterise",
    "route",
    "route_from",
    "same_water",
    "set_threads",
    "straight_route",
    "target_fields",
    "times_from",
    "times_to",
    "using_threads",
]
