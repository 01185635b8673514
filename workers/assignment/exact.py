"""Exact optimum of small sub-problems: Held-Karp per vehicle, combined across vehicles by
min-plus subset convolution.

For every vehicle ``v`` and subset ``S`` of ``T_q``, ``g_v(S)`` is the cheapest open path from
``v``'s start through exactly ``S`` (Held-Karp, O(mq 2^n n^2), vectorised over vehicles and over
all subsets of one size). The optimum is then ``F_mq(T_q)`` with
``F_v(S) = min_{U subset S} F_{v-1}(S \\ U) + g_v(U)``, which enumerates the 3^n pairs
``(S, U)`` once per vehicle. Both stages are exact, so this is ground truth for the tests.
Memory and time grow as 3^n: sub-problems above ``max_targets`` targets are refused.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, sub_costs
from driftfleet.workers.errors import AssignmentError

DEFAULT_MAX_TARGETS = 12
HARD_MAX_TARGETS = 14  # 3^14 = 4.8 M subset pairs: about a second and 100 MB


def open_path_table(costs: SubCosts) -> tuple[np.ndarray, np.ndarray]:
    """Held-Karp for open paths from every vehicle's start.

    Returns
    -------
    dp : numpy.ndarray
        ``(mq, 2^n, n)``: cheapest path from vehicle ``v`` visiting exactly subset ``S`` and
        ending at target ``j`` (``inf`` if ``j`` not in ``S``).
    g : numpy.ndarray
        ``(mq, 2^n)``: ``min_j dp``, with ``g[:, 0] = 0``.
    """
    n, mq = costs.n, costs.m
    full = 1 << n
    dp = np.full((mq, full, n), np.inf)
    bits = 1 << np.arange(n)
    dp[:, bits, np.arange(n)] = costs.start
    between = costs.between[costs.profile]  # (mq, n, n), per vehicle's profile
    popcount = np.array([bin(s).count("1") for s in range(full)])
    for size in range(1, n):
        masks = np.flatnonzero(popcount == size)
        layer = dp[:, masks, :]  # (mq, L, n)
        for j in range(n):
            todo = masks[(masks & bits[j]) == 0]
            if todo.size == 0:
                continue
            src = layer[:, (masks & bits[j]) == 0, :]  # (mq, L', n)
            vals = (src + between[:, None, :, j]).min(axis=2)
            dest = todo | bits[j]
            dp[:, dest, j] = np.minimum(dp[:, dest, j], vals)
    g = dp.min(axis=2)
    g[:, 0] = 0.0
    return dp, g


@lru_cache(maxsize=4)
def _subset_pairs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # All (S, U) with U a subset of S, built digit by digit in base 3 (element absent, in
    # S \ U, in U), then sorted by S so that a reduceat takes the min over each S.
    s = np.zeros(1, dtype=np.int64)
    u = np.zeros(1, dtype=np.int64)
    for b in range(n):
        bit = 1 << b
        s = np.concatenate([s, s | bit, s | bit])
        u = np.concatenate([u, u, u | bit])
    order = np.argsort(s, kind="stable")
    s, u = s[order], u[order]
    starts = np.flatnonzero(np.r_[True, np.diff(s) != 0])
    return s, u, starts


def exact_routes(costs: SubCosts) -> tuple[list[list[int]], float]:
    """Optimal routes (local indices) and their total time for one sub-problem."""
    n, mq = costs.n, costs.m
    if n == 0:
        return [[] for _ in range(mq)], 0.0
    dp, g = open_path_table(costs)
    s, u, starts = _subset_pairs(n)
    tables = [g[0]]
    for v in range(1, mq):
        vals = tables[-1][s ^ u] + g[v][u]
        tables.append(np.minimum.reduceat(vals, starts))
    full = (1 << n) - 1
    best = float(tables[-1][full])
    if not np.isfinite(best):
        raise AssignmentError("exact: no finite assignment exists", ("targets",))
    # Walk the tables back: which subset did each vehicle take?
    subsets = [0] * mq
    rest = full
    for v in range(mq - 1, 0, -1):
        cand = _submasks(rest)
        vals = tables[v - 1][rest ^ cand] + g[v][cand]
        pick = int(cand[int(np.argmin(vals))])
        subsets[v] = pick
        rest ^= pick
    subsets[0] = rest
    routes = [_path(dp[v], subsets[v], costs, v) for v in range(mq)]
    return routes, best


def _submasks(mask: int) -> np.ndarray:
    out = []
    sub = mask
    while True:
        out.append(sub)
        if sub == 0:
            break
        sub = (sub - 1) & mask
    return np.asarray(out, dtype=np.int64)


def _path(dp: np.ndarray, mask: int, costs: SubCosts, v: int) -> list[int]:
    # Reverse Held-Karp: find the last target, then the predecessor achieving the value.
    if mask == 0:
        return []
    between = costs.vehicle_between(v)
    j = int(np.argmin(dp[mask]))
    path = [j]
    while mask != (1 << j):
        prev_mask = mask ^ (1 << j)
        i = int(np.argmin(dp[prev_mask] + between[:, j]))
        path.append(i)
        mask, j = prev_mask, i
    return path[::-1]


def solve_exact(
    problem: Problem, subs: list[SubProblem], max_targets: int = DEFAULT_MAX_TARGETS
) -> list[list[int]]:
    """Optimal routes per fleet vehicle (global target indices).

    Raises
    ------
    AssignmentError
        Path ``("algorithm",)`` if a sub-problem has more than ``max_targets`` targets, path
        ``("options", "max_targets")`` if ``max_targets`` exceeds the hard limit.
    """
    if not 0 <= max_targets <= HARD_MAX_TARGETS:
        raise AssignmentError(
            f"max_targets must be between 0 and {HARD_MAX_TARGETS}, got {max_targets}",
            ("options", "max_targets"),
        )
    for sub in subs:
        if len(sub.targets) > max_targets:
            raise AssignmentError(
                f"the exact solver handles at most {max_targets} targets per capability; "
                f"capability {sub.capability!r} has {len(sub.targets)} (use dtaa, ga, "
                f"greedy or hgs instead)",
                ("algorithm",),
            )
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    for sub in subs:
        if not sub.targets:
            continue
        local, _ = exact_routes(sub_costs(problem, sub))
        for v, route in enumerate(local):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes
