"""Tiny scheduled instances (windows, waits, service, prizes, launch times) on given matrices,
and their brute-force optimum: every owner (or skip) of every target, every visiting order."""

from __future__ import annotations

import itertools
from dataclasses import replace
from functools import cache

import numpy as np
from driftfleet.workers.assignment import Problem, split
from driftfleet.workers.assignment.solution import route_schedule

from tests.assignment.instances import random_problem


def scheduled_problem(
    seed: int,
    objective: str = "total_time",
    *,
    n: int = 6,
    m: int = 2,
    windows: bool = True,
    prizes: bool = True,
    releases: bool = True,
    service: bool = True,
    endurance: float | None = None,
    n_caps: int = 1,
) -> Problem:
    """A random drift instance with tight-ish windows, some optional targets and two launch
    times; every window is wide enough that the direct leg of some vehicle can meet it."""
    base = random_problem(n, m, n_caps, seed=seed, multi_demand=0.0)
    rng = np.random.default_rng(100 + seed)
    release = np.where(np.arange(m) % 2 == 1, 200.0, 0.0) if releases else np.zeros(m)
    direct = (base.times[0, n:, :] + release[:, None]).min(axis=0)
    earliest = np.zeros(n)
    latest = np.full(n, np.inf)
    if windows:
        earliest = np.where(rng.random(n) < 0.6, direct + rng.uniform(0, 900, n), 0.0)
        wide = earliest + direct + rng.uniform(300, 1500, n)
        latest = np.where(rng.random(n) < 0.7, wide, np.inf)
    prize = np.full(n, np.inf)
    if prizes:
        prize = np.where(rng.random(n) < 0.5, rng.uniform(50, 1500, n), np.inf)
    return replace(
        base,
        service=rng.uniform(0, 120, n) if service else None,
        earliest=earliest,
        latest=latest,
        prize=prize,
        release=release,
        objective=objective,
        endurance=None if endurance is None else np.full(m, endurance),
    )


def brute_force_scheduled(problem: Problem) -> float:
    """The optimum of ``problem.objective`` including lost prizes, by enumeration."""

    @cache
    def best(k: int, members: frozenset[int]) -> float:
        # Least duration over orders meeting every window and the endurance (inf: none).
        if not members:
            return 0.0
        out = np.inf
        for order in itertools.permutations(sorted(members)):
            plan = route_schedule(problem, k, order)
            if plan.feasible and plan.duration <= problem.endurance[k]:
                out = min(out, plan.duration)
        return out

    per_sub = []  # per capability: list of (latest finish, prizes lost, total time)
    for sub in split(problem):
        options = []
        choices = []
        for t in sub.targets:
            owners = list(range(len(sub.vehicles)))
            if np.isfinite(problem.prize[t]):
                owners.append(-1)
            choices.append(owners)
        for owners in itertools.product(*choices):
            lost = sum(
                float(problem.prize[t]) for t, o in zip(sub.targets, owners, strict=True) if o < 0
            )
            total = 0.0
            finish = 0.0
            for v, k in enumerate(sub.vehicles):
                mine = frozenset(t for t, o in zip(sub.targets, owners, strict=True) if o == v)
                d = best(k, mine)
                total += d
                if mine:
                    finish = max(finish, float(problem.release[k]) + d)
            if np.isfinite(total):
                options.append((finish, lost, total))
        per_sub.append(options)
    if problem.objective == "makespan":
        return min(
            max(o[0] for o in combo) + sum(o[1] for o in combo)
            for combo in itertools.product(*per_sub)
        )
    return float(sum(min(o[1] + o[2] for o in options) for options in per_sub))
