"""Pure path planning in a drift field with obstacles (Bai et al. 2019, Section 3).

Field sampling, obstacle rasterising, the stencil digraph with eq. (5)/(6) weights, Dijkstra
time-to-go fields, the contract's cost matrix and route geometry. numpy and scipy only.

Examples
--------
>>> import numpy as np
>>> from driftfleet.workers.planning import PlanningSpec, Region, UniformField, cost_matrix
>>> spec = PlanningSpec(Region(0, 0, 100, 100), 10.0, 16, UniformField((0.2, 0.0)))
>>> cm = cost_matrix(spec, np.array([[95.0, 55.0]]), np.array([[5.0, 55.0]]), [1.0])
>>> round(float(cm.times[0, 1, 0]), 3)  # 90 m downstream at 1.2 m/s
75.0
"""

from .cost_matrix import CostMatrix, cost_matrix
from .fields import Field, GridField, LinearField, UniformField
from .graph import StencilGraph, build_graph
from .grid import MAX_CELLS, CellGrid, PlanningSpec, Region, check_positions, rasterise
from .kinematics import heading, move_times, net_speed
from .obstacles import CellMask, Obstacle, Polygon, Rectangle
from .routes import Route, route, straight_route
from .stencil import STENCILS, offsets
from .time_to_go import TargetFields, concat_fields, target_fields, times_from

__all__ = [
    "MAX_CELLS",
    "STENCILS",
    "CellGrid",
    "CellMask",
    "CostMatrix",
    "Field",
    "GridField",
    "LinearField",
    "Obstacle",
    "PlanningSpec",
    "Polygon",
    "Rectangle",
    "Region",
    "Route",
    "StencilGraph",
    "TargetFields",
    "UniformField",
    "build_graph",
    "check_positions",
    "concat_fields",
    "cost_matrix",
    "heading",
    "move_times",
    "net_speed",
    "offsets",
    "rasterise",
    "route",
    "straight_route",
    "target_fields",
    "times_from",
]
