"""Marginal-cost target ordering of DTAA, eqs. (11)-(12) (Section 5.2).

Starting from ``lambda_j = (p_j)``, repeatedly insert the unordered target and position with
the least increase of the open route's travel time, until every assigned target is placed.
This is cheapest insertion for open routes; with symmetric metric costs it keeps DTAA within
the duplicated-arborescence weight (Theorem 3).
"""

from __future__ import annotations

import numpy as np


def order_targets(
    start: np.ndarray, between: np.ndarray, targets: list[int] | tuple[int, ...]
) -> list[int]:
    """Order ``targets`` for one vehicle by repeated cheapest insertion (eqs. 11-12).

    Parameters
    ----------
    start : numpy.ndarray
        ``(nq,)`` times from the vehicle's start to each local target.
    between : numpy.ndarray
        ``(nq, nq)`` target-to-target times with the vehicle's profile.
    targets : sequence of int
        Local indices of the targets assigned to the vehicle (``o_j`` minus ``p_j``).

    Returns
    -------
    list of int
        The route ``lambda_j`` without the start node. Ties go to the lowest position, then
        the lowest target index, so the result is deterministic.
    """
    unordered = np.asarray(sorted(targets), dtype=np.int64)
    route: list[int] = []
    while unordered.size:
        r = np.asarray(route, dtype=np.int64)
        # Row k of `frm` holds the times out of the k-th node of lambda_j (start first).
        frm = np.vstack([start[None, :], between[r]]) if r.size else start[None, :]
        into = frm[:, unordered]  # (L+1, U): node k -> candidate
        marg = into.copy()
        if r.size:
            base = frm[np.arange(r.size), r]  # leg k -> k+1 of the current route
            out = between[unordered][:, r].T  # (L, U): candidate -> node k+1
            with np.errstate(invalid="ignore"):
                marg[:-1] = into[:-1] + out - base[:, None]
        marg = np.where(np.isnan(marg), np.inf, marg)
        k, u = np.unravel_index(int(np.argmin(marg)), marg.shape)
        route.insert(int(k), int(unordered[u]))
        unordered = np.delete(unordered, u)
    return route
