"""A request small enough to run as is from /docs: the paper's field and one obstacle."""

from typing import Any

JOB_REQUEST_EXAMPLE: dict[str, dict[str, Any]] = {
    "small": {
        "summary": "4 targets, 2 capabilities, 3 vehicles in the paper's drift field",
        "value": {
            "scenario": {
                "name": "docs example",
                "region": {"x_min": 0, "y_min": 0, "x_max": 1000, "y_max": 1000},
                "grid": {"cell_size": 25, "stencil": 16},
                "field": {"kind": "linear", "gradient": [[3e-4, 2e-4], [-2e-4, 3e-4]],
                          "offset": [0, 0]},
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
