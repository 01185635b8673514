"""Unconstrained reference results (routes and figures of every algorithm) written by the
code before mission constraints existed: ``python -m tests.assignment.golden OUT.json``.
The test compares today's results with them bit for bit."""

from __future__ import annotations

import json
import sys
from typing import Any

from driftfleet.workers.assignment import ALGORITHMS, solve

from tests.assignment.instances import random_problem

CASES = (
    {"n": 7, "m": 3, "n_caps": 1, "seed": 0},
    {"n": 9, "m": 4, "n_caps": 2, "seed": 1, "speeds": (1.0, 1.5)},
    {"n": 10, "m": 3, "n_caps": 1, "seed": 2, "symmetric": True},
)
OPTIONS: dict[str, dict[str, Any]] = {"hgs": {"max_iterations": 200}, "ga": {"generations": 30}}


def results() -> list[dict[str, Any]]:
    """Every algorithm on every case: routes, objective and bounds (floats as repr)."""
    out = []
    for case in CASES:
        problem = random_problem(**case)  # type: ignore[arg-type]
        for algorithm in ALGORITHMS:
            s = solve(problem, algorithm, seed=3, options=OPTIONS.get(algorithm, {}))
            out.append(
                {
                    "case": case["seed"],
                    "algorithm": algorithm,
                    "routes": [list(r) for r in s.routes],
                    "figures": [
                        repr(x)
                        for x in (s.objective, s.lower_bound, s.q, s.paper_lower_bound, s.paper_q)
                    ],
                }
            )
    return out


if __name__ == "__main__":
    with open(sys.argv[1], "w") as fh:
        json.dump(results(), fh, indent=1)
