"""Synthetic travel-time functions for the assignment-in-time tests, and an oracle for a leg's
arrival written from the contract's formula, independent of ``LegFunctions``' code."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
from driftfleet.workers.assignment import LegFunctions, Problem, split


def in_time(
    problem: Problem,
    departures: np.ndarray | None = None,
    seed: int = 0,
    amplitude: float = 0.3,
    period: float = 2400.0,
    end: bool = False,
) -> Problem:
    """``problem`` in a current that varies in time: every leg's time is its frozen time
    times ``1 + amplitude sin(2 pi t / period + phase)``, a random phase per leg (a tide
    that helps different legs at different times); with ``end`` the final legs (to a
    recovery point at each vehicle's start) vary too."""
    d = np.linspace(0.0, 3200.0, 9) if departures is None else np.asarray(departures, float)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, problem.times.shape)
    wave = 1 + amplitude * np.sin(2 * np.pi * d[:, None, None, None] / period + phase[None])
    times = problem.times[None] * wave
    n, m = problem.n_targets, problem.n_vehicles
    if end:
        back = problem.times[0, n:, :] + 0.0  # roughly the way back to the start
        wave_end = 1 + amplitude * np.sin(
            2 * np.pi * d[:, None, None] / period + rng.uniform(0, 2 * np.pi, (m, n))
        )
        end_times = back[None] * wave_end
    else:
        end_times = np.zeros((d.size, m, n))
    legs = LegFunctions(d, times, end_times)
    return replace(problem, times=legs.lower(), end_times=None, in_time=legs)


def oracle_arrival(departures: np.ndarray, samples: np.ndarray, t: float) -> float:
    """``A(t) = min(t + tau(t), min over d_k > t of d_k + tau_k)`` with ``tau`` by
    ``np.interp`` (linear, held outside); finite samples only."""
    own = t + float(np.interp(t, departures, samples))
    later = [d + s for d, s in zip(departures, samples, strict=True) if d > t]
    return min([own, *later])


def oracle_schedule(problem: Problem, k: int, route: list[int]) -> tuple[float, bool]:
    """Finish of vehicle ``k``'s route chained with :func:`oracle_arrival` (windows, waits,
    service, final leg) and whether every window is met."""
    legs = problem.in_time
    assert legs is not None
    d = legs.departures
    p = int(problem.profiles[k])
    now = float(problem.release[k])
    node = problem.n_targets + k
    ok = True

    def row(i: int) -> np.ndarray:
        return d[i] if d.ndim == 2 else d

    for t in route:
        arrive = oracle_arrival(row(node), legs.times[:, p, node, t], now)
        ok &= arrive <= problem.latest[t] * (1 + 1e-9) + 1e-9
        now = max(arrive, float(problem.earliest[t])) + float(problem.service[t])
        node = t
    if route:
        now = oracle_arrival(row(route[-1]), legs.end_times[:, k, route[-1]], now)
    return now, ok


def oracle_objective(problem: Problem, routes) -> float:
    """The objective of ``routes`` from the oracle's schedules (prizes of skipped targets
    included); ``inf`` if a window or an endurance breaks."""
    total, span = 0.0, 0.0
    for k, route in enumerate(routes):
        if not route:
            continue
        finish, ok = oracle_schedule(problem, k, list(route))
        duration = finish - float(problem.release[k])
        if not ok or duration > problem.endurance[k] * (1 + 1e-9):
            return float("inf")
        total += duration
        span = max(span, finish)
    seen = {t for r in routes for t in r}
    lost = sum(float(problem.prize[t]) for t in range(problem.n_targets) if t not in seen)
    return (span if problem.objective == "makespan" else total) + lost


def brute_force_in_time(problem: Problem) -> float:
    """The optimum by enumeration with the oracle: every owner (or skip, for an optional
    target) of every target, every visiting order; one capability."""
    (sub,) = split(problem)
    best = float("inf")
    choices = [
        [*sub.vehicles, -1] if np.isfinite(problem.prize[t]) else list(sub.vehicles)
        for t in sub.targets
    ]
    for owners in itertools.product(*choices):
        mine = [
            [t for t, o in zip(sub.targets, owners, strict=True) if o == k] for k in sub.vehicles
        ]
        orders = [list(itertools.permutations(r)) for r in mine]
        for combo in itertools.product(*orders):
            routes = [[] for _ in range(problem.n_vehicles)]
            for k, r in zip(sub.vehicles, combo, strict=True):
                routes[k] = list(r)
            best = min(best, oracle_objective(problem, routes))
    return best


def per_source(problem: Problem, seed: int = 0) -> Problem:
    """``problem`` (in time) with each source node's own departure times: its shared ones
    jittered by up to a third of their spacing (the samples keep their values, so the
    functions move)."""
    legs = problem.in_time
    assert legs is not None and legs.departures.ndim == 1
    d = legs.departures
    rows = legs.times.shape[2]
    spacing = float(np.min(np.diff(d))) if d.size > 1 else 1.0
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-spacing / 3, spacing / 3, (rows, d.size))
    moved = LegFunctions(d[None, :] + jitter, legs.times, legs.end_times)
    return replace(problem, times=moved.lower(), end_times=None, in_time=moved)
