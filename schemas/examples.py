"""Requests small enough to run as is: from /docs, in tests and in benchmarks."""

import copy
from typing import Any

JOB_REQUEST_EXAMPLE: dict[str, dict[str, Any]] = {
    "small": {
        "summary": "4 targets, 2 capabilities, 3 vehicles in the paper's drift field",
        "value": {
            "scenario": {
                "name": "docs example",
                "region": {"x_min": 0, "y_min": 0, "x_max": 1000, "y_max": 1000},
                "grid": {"cell_size": 25, "stencil": 16},
                "field": {
                    "kind": "linear",
                    "gradient": [[3e-4, 2e-4], [-2e-4, 3e-4]],
                    "offset": [0, 0],
                },
                "obstacles": [{"kind": "rectangle", "x": [400, 420], "y": [350, 500]}],
                "targets": [
                    {"id": "T1", "position": [200, 800], "demands": ["A"]},
                    {"id": "T2", "position": [700, 300], "demands": ["A", "B"]},
                    {"id": "T3", "position": [550, 450], "demands": ["B"]},
                    {"id": "T4", "position": [850, 850], "demands": ["A"]},
                ],
                "vehicles": [
                    {"id": "V1", "position": [100, 100], "capability": "A", "speed": 1.0},
                    {"id": "V2", "position": [900, 100], "capability": "A", "speed": 1.0},
                    {"id": "V3", "position": [300, 400], "capability": "B", "speed": 1.5},
                ],
                "communication_range": 900,
            },
            "algorithm": "dtaa",
            "seed": 0,
        },
    }
}


MATRIX_SCENARIO: dict[str, Any] = {
    "targets": [
        {"id": "T1", "position": [0, 10], "demands": ["A"]},
        {"id": "T2", "position": [10, 10], "demands": ["A"]},
    ],
    "vehicles": [{"id": "V1", "position": [0, 0], "capability": "A"}],
    "cost_matrix": {
        "nodes": ["T1", "T2", "V1"],
        "times": [[0, 10, 10], [12, 0, 14], [10, 14, 0]],
    },
}
"""Two targets and one vehicle with a caller-given cost matrix: the queue path, no planning."""


def small_scenario() -> dict[str, Any]:
    """A fresh copy of the /docs example's scenario (4 targets, 3 vehicles, 2 speeds)."""
    return copy.deepcopy(JOB_REQUEST_EXAMPLE["small"]["value"]["scenario"])


def matrix_scenario() -> dict[str, Any]:
    """A fresh copy of `MATRIX_SCENARIO`."""
    return copy.deepcopy(MATRIX_SCENARIO)
