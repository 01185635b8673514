"""The paper's Section 7 scenarios, regenerable from (n, |A|, index, seed).

Setting: a 1000 m square, field 1e-3 [0.3x + 0.2y, -0.2x + 0.3y] (v_c up to about 0.5 m/s),
vehicle speed 1 m/s, the three rectangular obstacles, 10 vehicles. Positions are uniform over the
region outside the obstacles (rejection sampling, with a margin of one cell so no point lands in a
blocked cell). Capabilities: the first |A| vehicles take one capability each so that every one is
present, the others draw uniformly, then the fleet is shuffled. Demands: each target draws how
many capabilities it needs, uniformly in 1..|A|, then which ones, uniformly without replacement.
The random stream is ``numpy.random.default_rng([seed, n, |A|, index])``.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

REGION = {"x_min": 0.0, "y_min": 0.0, "x_max": 1000.0, "y_max": 1000.0}
FIELD = {"kind": "linear", "gradient": [[3e-4, 2e-4], [-2e-4, 3e-4]], "offset": [0.0, 0.0]}
OBSTACLES: list[dict[str, Any]] = [
    {"kind": "rectangle", "x": [150.0, 300.0], "y": [100.0, 120.0]},
    {"kind": "rectangle", "x": [400.0, 420.0], "y": [350.0, 500.0]},
    {"kind": "rectangle", "x": [600.0, 750.0], "y": [600.0, 620.0]},
]
VEHICLES = 10
SPEED = 1.0
DEFAULT_SEED = 2019


def _free_points(rng: np.random.Generator, count: int, margin: float) -> np.ndarray:
    out: list[np.ndarray] = []
    while sum(len(o) for o in out) < count:
        p = rng.uniform(0.0, 1000.0, size=(count * 2, 2))
        ok = np.ones(len(p), dtype=bool)
        for ob in OBSTACLES:
            (x0, x1), (y0, y1) = ob["x"], ob["y"]
            inside = (
                (p[:, 0] >= x0 - margin)
                & (p[:, 0] <= x1 + margin)
                & (p[:, 1] >= y0 - margin)
                & (p[:, 1] <= y1 + margin)
            )
            ok &= ~inside
        out.append(p[ok])
    return np.concatenate(out)[:count]


def paper_scenario(
    n: int,
    heterogeneity: int,
    index: int = 0,
    seed: int = DEFAULT_SEED,
    cell_size: float = 10.0,
    stencil: int = 8,
    communication_range: float | None = None,
) -> dict[str, Any]:
    """One Section 7 scenario as a contract scenario dict."""
    if not 1 <= heterogeneity <= VEHICLES:
        raise ValueError(f"heterogeneity must be in 1..{VEHICLES}")
    rng = np.random.default_rng([seed, n, heterogeneity, index])
    caps = [f"C{q + 1}" for q in range(heterogeneity)]
    points = _free_points(rng, n + VEHICLES, margin=cell_size)
    fleet = caps + [caps[i] for i in rng.integers(0, heterogeneity, VEHICLES - heterogeneity)]
    fleet = [fleet[i] for i in rng.permutation(VEHICLES)]
    targets = []
    for j in range(n):
        k = int(rng.integers(1, heterogeneity + 1))
        chosen = sorted(rng.choice(heterogeneity, size=k, replace=False).tolist())
        targets.append(
            {
                "id": f"T{j + 1}",
                "position": points[j].round(3).tolist(),
                "demands": [caps[q] for q in chosen],
            }
        )
    vehicles = [
        {
            "id": f"V{k + 1}",
            "position": points[n + k].round(3).tolist(),
            "capability": fleet[k],
            "speed": SPEED,
        }
        for k in range(VEHICLES)
    ]
    return {
        "name": f"paper n{n} m{VEHICLES} |A|={heterogeneity} #{index} seed {seed}",
        "region": REGION,
        "grid": {"cell_size": cell_size, "planner": "stencil", "stencil": stencil},
        "field": FIELD,
        "obstacles": OBSTACLES,
        "targets": targets,
        "vehicles": vehicles,
        "communication_range": communication_range,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--n", type=int, default=50)
    parser.add_argument("--heterogeneity", type=int, default=3)
    parser.add_argument("--index", type=int, default=0)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--cell-size", type=float, default=10.0)
    parser.add_argument("--stencil", type=int, default=8)
    parser.add_argument("--communication-range", type=float, default=None)
    a = parser.parse_args(argv)
    json.dump(
        paper_scenario(
            a.n, a.heterogeneity, a.index, a.seed, a.cell_size, a.stencil, a.communication_range
        ),
        sys.stdout,
        indent=1,
    )
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
