"""Continuous optima to check planners against: closed form in a uniform current, and the
shooting of Zermelo's navigation extremals in a linear current (the paper's field).

For a current ``w(x) = G x + b`` and a vehicle of water speed ``v`` steering heading
``theta``, the time-optimal paths satisfy Zermelo's navigation equation

    x' = v cos(theta) + w_x,   y' = v sin(theta) + w_y,
    theta' = G10 sin^2(theta) + (G00 - G11) sin(theta) cos(theta) - G01 cos^2(theta),

so a path is fixed by its initial heading; shooting solves ``x(T; theta0) = target`` for
``(theta0, T)`` from several starting headings and keeps the fastest solution. Straight lines
are extremals only in a uniform current, so in the paper's field the optimum bends.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root


def uniform_time(d: np.ndarray, w: np.ndarray, v: float) -> float:
    """Least time to displace by ``d`` in the uniform current ``w`` (``inf`` if impossible):
    the smallest positive root of ``(w.w - v^2) T^2 - 2 (d.w) T + d.d = 0``."""
    a = float(w @ w - v * v)
    b = -2.0 * float(d @ w)
    c = float(d @ d)
    if c == 0.0:
        return 0.0
    if abs(a) < 1e-15:
        return c / -b if b < 0 else np.inf
    disc = b * b - 4 * a * c
    if disc < 0:
        return np.inf
    roots = [(-b + s * np.sqrt(disc)) / (2 * a) for s in (1.0, -1.0)]
    positive = [r for r in roots if r > 0]
    return min(positive) if positive else np.inf


def _rhs(gradient: np.ndarray, offset: np.ndarray, v: float):
    (a, b), (c, d) = gradient

    def f(_t: float, s: np.ndarray) -> np.ndarray:
        x, y, th = s
        cs, sn = np.cos(th), np.sin(th)
        return np.array(
            [
                v * cs + a * x + b * y + offset[0],
                v * sn + c * x + d * y + offset[1],
                c * sn * sn + (a - d) * sn * cs - b * cs * cs,
            ]
        )

    return f


def linear_time(
    gradient: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    v: float,
    offset: np.ndarray | None = None,
    tries: int = 5,
) -> float:
    """Least time from ``start`` to ``end`` in the linear current ``gradient @ x + offset``
    by shooting Zermelo extremals (no obstacles; ``inf`` if no shot converges)."""
    g = np.asarray(gradient, dtype=float)
    off = np.zeros(2) if offset is None else np.asarray(offset, dtype=float)
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    f = _rhs(g, off, v)
    d = end - start
    dist = float(np.hypot(*d))
    if dist == 0.0:
        return 0.0
    w_mid = g @ (0.5 * (start + end)) + off
    t_guess = uniform_time(d, w_mid, v)
    if not np.isfinite(t_guess):
        t_guess = dist / v
    water = d / t_guess - w_mid
    th_guess = float(np.arctan2(water[1], water[0]))

    def miss(p: np.ndarray) -> np.ndarray:
        th0, t_end = p
        if t_end <= 0:
            return np.array([1e6, 1e6])
        sol = solve_ivp(
            f, (0.0, t_end), [start[0], start[1], th0], rtol=1e-11, atol=1e-9, method="DOP853"
        )
        return (sol.y[:2, -1] - end) / dist

    best = np.inf
    for k in range(tries):
        guess = np.array([th_guess + 0.15 * (k - tries // 2), t_guess])
        res = root(miss, guess, method="hybr", options={"xtol": 1e-12})
        if res.success and np.max(np.abs(miss(res.x))) < 1e-8 and res.x[1] > 0:
            best = min(best, float(res.x[1]))
    return best
