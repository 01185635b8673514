"""Large scenarios for the scale benchmark: the paper's field and obstacles on its 1 km
square, at a chosen number of cells, targets, vehicles and distinct speeds."""

from __future__ import annotations

from typing import Any

import numpy as np

from driftfleet.paper.scenarios import FIELD, OBSTACLES, REGION, _free_points

SPEEDS = (1.0, 1.5, 2.0, 2.5)


def scale_scenario(
    side: int, targets: int, vehicles: int = 10, speeds: int = 1, stencil: int = 16, seed: int = 0
) -> dict[str, Any]:
    """``side`` x ``side`` cells, one capability, vehicle speeds cycling through ``speeds``
    of SPEEDS; positions uniform outside the obstacles (seeded)."""
    rng = np.random.default_rng([seed, side, targets, vehicles, speeds])
    cell = 1000.0 / side
    pts = _free_points(rng, targets + vehicles, margin=2 * cell)
    return {
        "region": REGION,
        "grid": {"cell_size": cell, "stencil": stencil},
        "field": FIELD,
        "obstacles": OBSTACLES,
        "targets": [
            {"id": f"T{i + 1}", "position": pts[i].round(3).tolist(), "demands": ["A"]}
            for i in range(targets)
        ],
        "vehicles": [
            {
                "id": f"V{k + 1}",
                "position": pts[targets + k].round(3).tolist(),
                "capability": "A",
                "speed": SPEEDS[k % speeds],
            }
            for k in range(vehicles)
        ],
    }
