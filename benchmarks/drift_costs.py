"""Closed-form asymmetric travel times for random assignment instances (no path planning):
straight lines through the paper's linear field, shared by the assignment benchmark and tests."""

from __future__ import annotations

import numpy as np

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
