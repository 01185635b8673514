"""Brute-force optimum for tiny instances: every split of targets over vehicles, every order."""

from __future__ import annotations

import itertools

from driftfleet.workers.assignment import Problem, route_duration, route_time, split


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


def brute_force_mission(problem: Problem) -> float:
    """Optimum of ``problem.objective`` with service times, recovery points and endurances:
    every split of each capability's targets, each vehicle's best order (the shortest
    duration, which is best for both objectives), splits breaking an endurance skipped."""
    values = []
    for sub in split(problem):
        best = float("inf")
        for owners in itertools.product(range(len(sub.vehicles)), repeat=len(sub.targets)):
            durations = []
            for v, k in enumerate(sub.vehicles):
                mine = [t for t, o in zip(sub.targets, owners, strict=True) if o == v]
                d = min(route_duration(problem, k, p) for p in itertools.permutations(mine))
                if d > problem.endurance[k]:
                    break
                durations.append(d)
            else:
                value = max(durations) if problem.objective == "makespan" else sum(durations)
                best = min(best, value)
        values.append(best)
    return max(values) if problem.objective == "makespan" else float(sum(values))
