"""Exact optimum with time windows, release times and optional targets: Held-Karp on earliest
finish times, combined across vehicles by subset convolution, then over the visited subsets.

For vehicle ``v``, subset ``S`` and last target ``j``, ``F_v(S, j)`` is the earliest time at
which ``v`` can finish serving ``j`` having served exactly ``S``, leaving at its release time
and waiting where it is early; ``inf`` when no order meets the windows. The earliest finish
dominates: every later event of a route is a non-decreasing function of it (waiting is
allowed), so a later finish at ``(S, j)`` can never help, and

``F_v(S + j, j) = max(min_i F_v(S, i) + t(i, j), e_j) + s_j``  if that minimum is ``<= l_j``.

A route's duration is ``min_j F_v(S, j) + end_v(j) - release_v`` (``inf`` beyond the
endurance). Total time: the min-plus convolution of the durations over the vehicles gives the
least total time ``T(S)`` serving exactly ``S``; the optimum is ``min_S T(S) + P(S')``, ``P(S')``
the prizes of the targets left out (``inf`` if one is required). Makespan: the max-convolution of
the finishes gives the least latest finish ``M_q(S)`` per capability ``q``; the optimum is
``min_c c + sum_q min {P_q(S') : M_q(S) <= c}`` over the finitely many candidate values ``c``
of the ``M_q``, and within the chosen subsets the routes are those of least total time whose
every finish is at most ``c`` (ties in the makespan broken by the total time, exactly). Every
step is exact; time and memory grow as ``3^n`` per capability, hence ``max_targets``.

In time (legs as functions of their departure, :mod:`workers.assignment.leg_functions`) the
recursion reads ``F_v(S + j, j) = max(min_i A_ij(F_v(S, i)), e_j) + s_j`` with ``A_ij`` the
arrival of leg ``i -> j`` ready at ``F_v(S, i)``, and the final leg likewise. The arrival
functions are non-decreasing (FIFO: holding station is allowed), so the earliest finish still
dominates and the programme is exact for the sampled functions. Problems in time always come
here (the branch-and-cut models no clock), within the same ``max_targets``.
"""

from __future__ import annotations

import numpy as np
from driftfleet.workers.assignment.exact import submasks, subset_pairs
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, infeasible, sub_costs
from driftfleet.workers.errors import AssignmentError

HARD_MAX_TARGETS = 14  # 3^14 = 4.8 M subset pairs: about a second and 100 MB


def finish_table(costs: SubCosts) -> np.ndarray:
    """``(mq, 2^n, n)`` earliest service finish ``F_v(S, j)`` (module docstring)."""
    n, mq = costs.n, costs.m
    full = 1 << n
    dp = np.full((mq, full, n), np.inf)
    bits = 1 << np.arange(n)
    vehicles = np.arange(mq)[:, None]
    targets = np.arange(n)
    arrive = costs.arrival(vehicles, n + vehicles, targets[None, :], costs.release[:, None])
    first = np.maximum(arrive, costs.earliest[None, :]) + costs.service[None, :]
    dp[:, bits, targets] = np.where(arrive <= costs.latest[None, :], first, np.inf)
    popcount = np.array([bin(s).count("1") for s in range(full)])
    for size in range(1, n):
        masks = np.flatnonzero(popcount == size)
        layer = dp[:, masks, :]
        for j in range(n):
            free = (masks & bits[j]) == 0
            if not free.any():
                continue
            # Every predecessor i leaves at its own finish; FIFO makes the earliest the best.
            into = costs.arrival(vehicles[:, :, None], targets, j, layer[:, free, :])
            reach = into.min(axis=2)  # (mq, L')
            done = np.maximum(reach, costs.earliest[j]) + costs.service[j]
            dp[:, masks[free] | bits[j], j] = np.where(reach <= costs.latest[j], done, np.inf)
    return dp


def durations(costs: SubCosts, dp: np.ndarray) -> np.ndarray:
    """``(mq, 2^n)`` least duration of vehicle ``v`` serving exactly ``S`` (0 for none)."""
    home = costs.end_arrival(np.arange(costs.m)[:, None, None], np.arange(costs.n), dp)
    g = home.min(axis=2) - costs.release[:, None]
    g[g > costs.endurance[:, None]] = np.inf
    g[:, 0] = 0.0
    return g


def convolve(g: np.ndarray, combine: str) -> list[np.ndarray]:
    """Tables ``F_0..F_{mq-1}``: ``F_v(S)`` the best of the first ``v + 1`` vehicles serving
    exactly ``S``, by ``+`` (total time) or ``max`` (makespan)."""
    n = int(g.shape[1]).bit_length() - 1
    s, u, starts = subset_pairs(n)
    op = np.add if combine == "sum" else np.maximum
    tables = [g[0]]
    for v in range(1, g.shape[0]):
        tables.append(np.minimum.reduceat(op(tables[-1][s ^ u], g[v][u]), starts))
    return tables


def lost_prizes(costs: SubCosts) -> np.ndarray:
    """``(2^n,)`` the prizes of the targets outside each subset (``inf``: a required one)."""
    masks = np.arange(1 << costs.n)
    out = np.zeros(masks.size)
    for j in range(costs.n):
        out += np.where(masks & (1 << j), 0.0, costs.prize[j])
    return out


def _split_subset(tables: list[np.ndarray], g: np.ndarray, mask: int, combine: str) -> list[int]:
    # Walk the tables back: which subset did each vehicle take?
    op = np.add if combine == "sum" else np.maximum
    subsets = [0] * g.shape[0]
    rest = mask
    for v in range(g.shape[0] - 1, 0, -1):
        cand = submasks(rest)
        pick = int(cand[int(np.argmin(op(tables[v - 1][rest ^ cand], g[v][cand])))])
        subsets[v] = pick
        rest ^= pick
    subsets[0] = rest
    return subsets


def _path(dp: np.ndarray, mask: int, costs: SubCosts, v: int) -> list[int]:
    # Reverse Held-Karp: the last target, then a predecessor reproducing each finish.
    if mask == 0:
        return []
    targets = np.arange(costs.n)
    j = int(np.argmin(costs.end_arrival(v, targets, dp[mask])))
    path = [j]
    while mask != (1 << j):
        prev = mask ^ (1 << j)
        reach = costs.arrival(v, targets, j, dp[prev])
        done = np.where(
            reach <= costs.latest[j],
            np.maximum(reach, costs.earliest[j]) + costs.service[j],
            np.inf,
        )
        i = int(np.argmin(done))
        path.append(i)
        mask, j = prev, i
    return path[::-1]


def _routes(costs: SubCosts, dp: np.ndarray, g: np.ndarray, mask: int) -> list[list[int]]:
    tables = convolve(g, "sum")
    subsets = _split_subset(tables, g, mask, "sum")
    return [_path(dp[v], subsets[v], costs, v) for v in range(costs.m)]


def _infeasible(problem: Problem, sub: SubProblem, costs: SubCosts) -> Exception:
    required = [j for j in range(costs.n) if not np.isfinite(costs.prize[j])]
    return infeasible(
        problem,
        sub,
        required or list(range(costs.n)),
        "no schedule of them meets their time windows and the vehicles' endurances (exact search)",
        proven=True,
    )


def solve_scheduled_exact(
    problem: Problem, subs: list[SubProblem], max_targets: int
) -> list[list[int]]:
    """Optimal routes per fleet vehicle (global target indices) with windows, release times
    and prizes, for either objective (module docstring).

    Raises
    ------
    AssignmentError
        Path ``("algorithm",)`` if a capability has more than ``max_targets`` targets, path
        ``("options", "max_targets")`` beyond the hard limit.
    InfeasibleError
        If no schedule of some capability's required targets meets the windows and
        endurances (proven).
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
                f"capability {sub.capability!r} has {len(sub.targets)} (use dtaa, greedy or "
                "hgs instead)",
                ("algorithm",),
            )
    work = []
    for sub in subs:
        if not sub.targets:
            continue
        costs = sub_costs(problem, sub)
        dp = finish_table(costs)
        work.append((sub, costs, dp, durations(costs, dp), lost_prizes(costs)))
    chosen: list[tuple[int, np.ndarray]] = []  # (subset, durations to convolve) per capability
    if problem.objective == "makespan":
        chosen = _makespan_subsets(problem, work)
    else:
        for sub, costs, _, g, lost in work:
            value = convolve(g, "sum")[-1] + lost
            best = int(np.argmin(value))
            if not np.isfinite(value[best]):
                raise _infeasible(problem, sub, costs)
            chosen.append((best, g))
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    for (sub, costs, dp, _, _), (mask, g) in zip(work, chosen, strict=True):
        for v, route in enumerate(_routes(costs, dp, g, mask)):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes


def _makespan_subsets(
    problem: Problem, work: list[tuple[SubProblem, SubCosts, np.ndarray, np.ndarray, np.ndarray]]
) -> list[tuple[int, np.ndarray]]:
    spans = []
    for sub, costs, _, g, lost in work:
        finish = np.where(np.isfinite(g), g + costs.release[:, None], np.inf)
        finish[:, 0] = 0.0
        span = convolve(finish, "max")[-1]
        if not np.isfinite(span + lost).any():
            raise _infeasible(problem, sub, costs)
        spans.append((finish, span, lost))
    candidates = np.unique(np.concatenate([[0.0]] + [s[np.isfinite(s)] for _, s, _ in spans]))
    total = candidates.copy()
    for _, span, lost in spans:
        # Least prize lost among subsets finishing by each candidate.
        order = np.argsort(span, kind="stable")
        cheapest = np.minimum.accumulate(lost[order])
        at = np.searchsorted(span[order], candidates, side="right") - 1
        total += np.where(at >= 0, cheapest[np.maximum(at, 0)], np.inf)
    cap = float(candidates[int(np.argmin(total))])
    chosen = []
    for (_, _, _, g, _), (finish, span, lost) in zip(work, spans, strict=True):
        capped = np.where(finish <= cap, g, np.inf)
        total_time = convolve(capped, "sum")[-1]
        least = np.min(np.where(span <= cap, lost, np.inf))
        # Among the subsets losing the least prize within the cap, the least total time.
        value = np.where((span <= cap) & (lost == least), total_time, np.inf)
        chosen.append((int(np.argmin(value)), capped))
    return chosen
