"""Move stencils (the paper's Fig. 1 and two finer ones) and which cells a move touches.

The 16- and 32-direction stencils are the primitive vectors of Chebyshev length <= 2 and <= 3
(Farey neighbours), so consecutive directions have determinant 1: every lattice displacement
is a non-negative *integer* combination of the two moves bracketing it, and in a uniform
current the graph time between cell centres equals the stencil's polygonal bound exactly.
"""

from __future__ import annotations

from functools import cache
from math import gcd

import numpy as np

STENCILS = (8, 16, 32)
_REACH = {8: 1, 16: 2, 32: 3}

#: Tolerance (in cell sizes) within which a segment grazing a cell counts as touching it;
#: it turns "through a shared corner" into "touching both side cells", i.e. no corner cutting.
TOUCH_TOLERANCE = 1e-9


@cache
def offsets(stencil: int) -> np.ndarray:
    """Integer moves ``(dx, dy)`` of a stencil, shape ``(stencil, 2)``, sorted by angle."""
    if stencil not in _REACH:
        raise ValueError(f"stencil must be one of {STENCILS}, got {stencil}")
    reach = _REACH[stencil]
    moves = [
        (dx, dy)
        for dx in range(-reach, reach + 1)
        for dy in range(-reach, reach + 1)
        if (dx, dy) != (0, 0) and gcd(abs(dx), abs(dy)) == 1
    ]
    moves.sort(key=lambda m: np.arctan2(m[1], m[0]) % (2 * np.pi))
    out = np.array(moves, dtype=np.intp)
    assert out.shape[0] == stencil
    out.setflags(write=False)
    return out


def segment_hits(
    start: np.ndarray, end: np.ndarray, origin: tuple[float, float], cell: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells whose closed square a segment touches, for a batch of segments.

    Parameters
    ----------
    start, end : ndarray, shape (s, 2)
        Segment ends in metres.
    origin : tuple of float
        Lower-left corner of cell ``(0, 0)``.
    cell : float
        Cell size.

    Returns
    -------
    ix, iy : ndarray of int, shape (s, c)
        Candidate cell indices (the segments' padded bounding boxes).
    hit : ndarray of bool, shape (s, c)
        Whether the segment touches that cell (slab test with ``TOUCH_TOLERANCE``).
    """
    start = np.asarray(start, dtype=float).reshape(-1, 2)
    end = np.asarray(end, dtype=float).reshape(-1, 2)
    org = np.asarray(origin, dtype=float)
    a = (start - org) / cell
    b = (end - org) / cell
    tol = TOUCH_TOLERANCE * (1.0 + np.abs(np.maximum(np.abs(a), np.abs(b))))
    lo = np.floor(np.minimum(a, b) - tol).astype(np.intp)
    hi = np.floor(np.maximum(a, b) + tol).astype(np.intp)
    span = hi - lo + 1
    wx, wy = int(span[:, 0].max(initial=1)), int(span[:, 1].max(initial=1))
    gx, gy = np.meshgrid(np.arange(wx), np.arange(wy), indexing="ij")
    ix = lo[:, 0:1] + gx.reshape(1, -1)
    iy = lo[:, 1:2] + gy.reshape(1, -1)
    valid = (ix <= hi[:, 0:1]) & (iy <= hi[:, 1:2])
    # Liang-Barsky clip of the parametric segment a + t (b - a), t in [0, 1], to each square.
    t_lo = np.zeros(ix.shape)
    t_hi = np.ones(ix.shape)
    for axis, idx in ((0, ix), (1, iy)):
        p0 = a[:, axis : axis + 1]
        dp = (b - a)[:, axis : axis + 1]
        box_lo = idx - tol[:, axis : axis + 1]
        box_hi = idx + 1 + tol[:, axis : axis + 1]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t1 = (box_lo - p0) / dp
            t2 = (box_hi - p0) / dp
        still = np.abs(dp) < 1e-15
        inside_slab = (p0 >= box_lo) & (p0 <= box_hi)
        t_enter = np.where(still, np.where(inside_slab, 0.0, np.inf), np.minimum(t1, t2))
        t_exit = np.where(still, np.where(inside_slab, 1.0, -np.inf), np.maximum(t1, t2))
        t_lo = np.maximum(t_lo, t_enter)
        t_hi = np.minimum(t_hi, t_exit)
    hit = valid & (t_lo <= t_hi)
    return ix, iy, hit


@cache
def swept_cells(stencil: int) -> tuple[np.ndarray, ...]:
    """For each move of ``offsets(stencil)``, the cell offsets its centre-to-centre segment
    touches (source and destination included), as ``(c, 2)`` integer arrays."""
    out = []
    for dx, dy in offsets(stencil):
        ix, iy, hit = segment_hits(
            np.array([[0.0, 0.0]]), np.array([[float(dx), float(dy)]]), (-0.5, -0.5), 1.0
        )
        cells = np.stack([ix[hit], iy[hit]], axis=1).astype(np.intp)
        cells.setflags(write=False)
        out.append(cells)
    return tuple(out)
