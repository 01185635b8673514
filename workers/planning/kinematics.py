"""Eqs. (1), (5) and (6): how fast a vehicle of water speed ``v`` makes good along a direction.

With current ``w`` and a unit direction ``d``, eq. (1) asks for a heading ``psi`` with
``v [cos psi, sin psi] + w = v_net d``. Squaring gives eq. (5),
``v_net^2 - 2 (w.d) v_net - (v^2 - |w|^2) = 0``, whose larger root is
``v_net = w.d + sqrt(v^2 - (w x d)^2)``. A real root needs ``|w x d| <= v`` (eq. 6,
``|sin(theta_net - theta_c)| <= v / v_c``) and the move needs ``v_net > 0``; when ``|w| > v``
both roots can be positive and the larger one is the faster way to make that course.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.planning.fields import Field


def net_speed(current: np.ndarray, direction: np.ndarray, speed: float) -> np.ndarray:
    """Ground speed ``v_net`` along each unit ``direction`` (k, 2) in ``current`` (k, 2).

    Returns 0 where the course is infeasible (eq. 6 fails or ``v_net <= 0``), so callers test
    ``> 0`` once instead of carrying NaNs through the arithmetic.
    """
    along = np.einsum("ij,ij->i", current, direction)
    across = current[:, 0] * direction[:, 1] - current[:, 1] * direction[:, 0]
    disc = speed * speed - across * across
    vnet = along + np.sqrt(np.maximum(disc, 0.0))
    return np.where((disc >= 0.0) & (vnet > 0.0), vnet, 0.0)


def heading(current: np.ndarray, direction: np.ndarray, speed: float) -> np.ndarray:
    """Heading ``psi`` (rad, from +x counter-clockwise) solving eq. (1); NaN if infeasible."""
    vnet = net_speed(current, direction, speed)
    water = vnet[:, None] * direction - current
    psi = np.arctan2(water[:, 1], water[:, 0])
    return np.where(vnet > 0.0, psi, np.nan)


def move_times(start: np.ndarray, end: np.ndarray, field: Field, speed: float) -> np.ndarray:
    """Time (s) of straight moves ``start[i] -> end[i]`` at the current of each midpoint.

    The midpoint is exact for a linear field along the move (the mean of its two ends) and
    second-order accurate otherwise, and it makes a move and its reverse see the same
    current. Zero-length moves take zero time whatever the current; infeasible ones ``inf``.
    """
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    delta = end - start
    length = np.hypot(delta[:, 0], delta[:, 1])
    times = np.zeros(length.shape)
    moving = length > 0.0
    if np.any(moving):
        d = delta[moving] / length[moving, None]
        w = field.sample(0.5 * (start[moving] + end[moving]))
        vnet = net_speed(w, d, speed)
        with np.errstate(divide="ignore"):
            times[moving] = np.where(vnet > 0.0, length[moving] / vnet, np.inf)
    return times


def move_headings(start: np.ndarray, end: np.ndarray, field: Field, speed: float) -> np.ndarray:
    """Heading (rad) to steer on each straight move, with the current ``move_times`` uses."""
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    delta = end - start
    length = np.hypot(delta[:, 0], delta[:, 1])
    out = np.full(length.shape, np.nan)
    moving = length > 0.0
    if np.any(moving):
        d = delta[moving] / length[moving, None]
        w = field.sample(0.5 * (start[moving] + end[moving]))
        out[moving] = heading(w, d, speed)
    return out
