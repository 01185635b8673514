"""Small named instances and independent oracles shared by the planning tests."""

from __future__ import annotations

import numpy as np
from driftfleet.workers.planning import LinearField, PlanningSpec, Rectangle, Region

PAPER_GRADIENT = ((3e-4, 2e-4), (-2e-4, 3e-4))
PAPER_OBSTACLES = (
    Rectangle((150, 300), (100, 120)),
    Rectangle((400, 420), (350, 500)),
    Rectangle((600, 750), (600, 620)),
)


def paper_spec(cell_size: float = 10.0, stencil: int = 8, planner: str = "stencil") -> PlanningSpec:
    """Section 7 of the paper: 1 km square, linear field, three rectangles (the paper's
    stencil planner unless ``planner`` says otherwise)."""
    return PlanningSpec(
        Region(0, 0, 1000, 1000),
        cell_size,
        stencil,
        LinearField(PAPER_GRADIENT),
        PAPER_OBSTACLES,
        planner,
    )


def boxed_in_spec() -> tuple[PlanningSpec, np.ndarray, np.ndarray]:
    """The paper's setting at 20 m cells plus a walled box around (510, 510): the targets
    and vehicles (T2 and V2 inside the box, the others outside)."""
    spec = paper_spec(20.0, 8)
    box = (
        Rectangle((460, 560), (460, 480)),
        Rectangle((460, 560), (540, 560)),
        Rectangle((460, 480), (460, 560)),
        Rectangle((540, 560), (460, 560)),
    )
    spec = PlanningSpec(spec.region, 20.0, 8, spec.field, spec.obstacles + box, "stencil")
    targets = np.array([[100.0, 200.0], [510.0, 510.0]])
    vehicles = np.array([[50.0, 50.0], [500.0, 500.0]])
    return spec, targets, vehicles


def ground_speed(w: np.ndarray, u: np.ndarray, v: float) -> float:
    """Largest ``s > 0`` with ``|s u - w| = v`` (independent of the package's eq. 5 code)."""
    # |s u - w|^2 = v^2  ->  s^2 - 2 (u.w) s + (w.w - v^2) = 0
    b = -2.0 * float(u @ w)
    c = float(w @ w - v * v)
    disc = b * b - 4 * c
    if disc < 0:
        return 0.0
    s = (-b + np.sqrt(disc)) / 2
    return s if s > 0 else 0.0


def stencil_gauge(d: np.ndarray, w: np.ndarray, v: float, moves: np.ndarray) -> np.ndarray:
    """Least time to displace by each row of ``d`` (unit cells) with non-negative
    combinations of the stencil ``moves`` in uniform current ``w``.

    This is the LP ``min sum a_k t_k, sum a_k m_k = d, a >= 0``. For ``|w| < v`` the points
    ``m_k / t_k`` lie on the circle ``|x - w| = v`` around the origin, so the optimum uses the
    two moves whose angles bracket ``d``; rows are solved vectorised over those pairs.
    """
    d = np.atleast_2d(np.asarray(d, dtype=float))
    m = np.asarray(moves, dtype=float)
    order = np.argsort(np.arctan2(m[:, 1], m[:, 0]))
    m = m[order]
    length = np.hypot(m[:, 0], m[:, 1])
    t = np.array(
        [lk / max(ground_speed(w, mk / lk, v), 1e-300) for mk, lk in zip(m, length, strict=True)]
    )
    ang_m = np.arctan2(m[:, 1], m[:, 0])
    ang_d = np.arctan2(d[:, 1], d[:, 0])
    j = np.searchsorted(ang_m, ang_d, side="right") % len(m)
    i = (j - 1) % len(m)
    a, b = m[i], m[j]
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    ca = (d[:, 0] * b[:, 1] - d[:, 1] * b[:, 0]) / det
    cb = (a[:, 0] * d[:, 1] - a[:, 1] * d[:, 0]) / det
    return ca * t[i] + cb * t[j]
