"""Brute-force optimum for tiny instances: every split of targets over vehicles, every order."""

from __future__ import annotations

import itertools

from driftfleet.workers.assignment import Problem, route_time, split


def brute_force(problem: Problem) -> float:
    total = 0.0
    for sub in split(problem):
        best = float("inf")
        for owners in itertools.product(range(len(sub.vehicles)), repeat=len(sub.targets)):
            cost = 0.0
            for v, k in enumerate(sub.vehicles):
                mine = [t for t, o in zip(sub.targets, owners, strict=True) if o == v]
                cost += min(route_time(problem, k, p) for p in itertools.permutations(mine))
                if cost >= best:
                    break
            best = min(best, cost)
        total += best
    return total
