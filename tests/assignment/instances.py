"""Small named and random instances for the assignment tests."""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment import Problem

from benchmarks.drift_costs import GRADIENT, drift_times

REGION = 1000.0


def max_current(drift: float = 1.0) -> float:
    """Strongest current ``drift_times`` uses anywhere in the square (at a corner, because
    the field is linear); vehicles faster than this reach every point."""
    corners = np.array([[0, 0], [REGION, 0], [0, REGION], [REGION, REGION]])
    return float(drift * np.linalg.norm(corners @ GRADIENT.T, axis=1).max())


def random_problem(
    n: int,
    m: int,
    n_caps: int = 1,
    seed: int = 0,
    *,
    symmetric: bool = False,
    drift: float = 1.0,
    speeds: tuple[float, ...] = (1.0,),
    communication_range: float | None = None,
    multi_demand: float = 0.3,
) -> Problem:
    """Random targets and vehicles in a 1 km square; ``symmetric`` gives Euclidean times.

    With several ``speeds`` each vehicle gets a random one (one profile per speed). Every
    capability is held by at least one vehicle; targets demand one capability, plus with
    probability ``multi_demand`` a second one.
    """
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, REGION, size=(n + m, 2))
    caps = [f"C{i}" for i in range(n_caps)]
    vcaps = [caps[k % n_caps] for k in range(m)]
    rng.shuffle(vcaps)
    demands = []
    for _ in range(n):
        d = [caps[int(rng.integers(n_caps))]]
        if n_caps > 1 and rng.random() < multi_demand:
            other = caps[int(rng.integers(n_caps))]
            if other not in d:
                d.append(other)
        demands.append(tuple(d))
    slices = []
    for s in speeds:
        if symmetric:
            full = np.linalg.norm(pts[:, None] - pts[None], axis=-1) / s
        else:
            full = drift_times(pts, speed=s, drift=drift)
        slices.append(full[:, :n])
    profiles = rng.integers(0, len(speeds), size=m)
    return Problem(
        times=np.stack(slices),
        target_ids=tuple(f"T{i + 1}" for i in range(n)),
        vehicle_ids=tuple(f"V{k + 1}" for k in range(m)),
        demands=tuple(demands),
        capabilities=tuple(vcaps),
        profiles=profiles,
        vehicle_positions=pts[n:],
        communication_range=communication_range,
    )
