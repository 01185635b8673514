"""Small named and random instances for the assignment tests."""

from __future__ import annotations

import numpy as np

from workers.assignment import Problem

REGION = 1000.0
GRADIENT = 1e-3 * np.array([[0.3, 0.2], [-0.2, 0.3]])  # the paper's linear drift field


def drift_times(points: np.ndarray, speed: float = 1.0, drift: float = 1.0) -> np.ndarray:
    """Straight-line times from every point to every point in the paper's linear field,
    with the mean current of the two endpoints as a uniform current (asymmetric)."""
    d = points[None, :, :] - points[:, None, :]
    dist = np.linalg.norm(d, axis=-1)
    cur = drift * 0.5 * ((points @ GRADIENT.T)[:, None, :] + (points @ GRADIENT.T)[None, :, :])
    with np.errstate(invalid="ignore", divide="ignore"):
        u = d / dist[..., None]
        along = (cur * u).sum(-1)
        across2 = (cur * cur).sum(-1) - along**2
        disc = speed**2 - across2
        # Ground speed along the segment when the heading cancels the cross current; the
        # leg is impossible (inf) when the cross current alone beats the vehicle
        # (disc < 0) or the head current pushes it back (ground <= 0).
        ground = along + np.sqrt(np.where(disc >= 0, disc, 0.0))
        t = np.where((disc >= 0) & (ground > 0), dist / ground, np.inf)
    t[dist == 0] = 0.0
    return t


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
