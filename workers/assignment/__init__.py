"""Pure task assignment (Bai et al. 2019): split by capability, DTAA, GA, greedy, exact, HGS
and lower bounds, with legs fixed or in time (:class:`LegFunctions`). Depends on numpy, scipy
and pyvrp only.

Example
-------
>>> import numpy as np
>>> from driftfleet.workers.assignment import Problem, solve
>>> times = np.array([[[0.0, 5.0], [5.0, 0.0], [3.0, 9.0]]])  # 2 targets, 1 vehicle
>>> p = Problem(times, ("T1", "T2"), ("V1",), (("A",), ("A",)), ("A",),
...             np.array([0]), np.zeros((1, 2)))
>>> solve(p, "dtaa").routes_by_id(p)
{'V1': ['T1', 'T2']}
"""

from driftfleet.workers.assignment.bounds import lower_bound, paper_lower_bound
from driftfleet.workers.assignment.leg_functions import LegFunctions
from driftfleet.workers.assignment.problem import OBJECTIVES, Problem
from driftfleet.workers.assignment.solution import (
    Solution,
    check_routes,
    makespan,
    objective,
    route_duration,
    route_time,
    total_time,
)
from driftfleet.workers.assignment.solve import ALGORITHMS, UNCONSTRAINED_ONLY, evaluate, solve
from driftfleet.workers.assignment.split import SubProblem, split

__all__ = [
    "ALGORITHMS",
    "OBJECTIVES",
    "UNCONSTRAINED_ONLY",
    "LegFunctions",
    "Problem",
    "Solution",
    "SubProblem",
    "check_routes",
    "evaluate",
    "lower_bound",
    "makespan",
    "objective",
    "paper_lower_bound",
    "route_duration",
    "route_time",
    "solve",
    "split",
    "total_time",
]
