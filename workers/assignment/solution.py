"""The result of an assignment run, and the objectives (eq. 2 with service time, or the
makespan) and the feasibility checks on it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.schedule import Schedule, chain, chain_at
from driftfleet.workers.errors import AssignmentError


@dataclass(frozen=True)
class Solution:
    """Routes and quality figures of one run.

    Attributes
    ----------
    algorithm : str
    seed : int
    routes : tuple of tuple of int
        Per vehicle index ``k``, the ordered global target indices it visits.
    objective : float
        The chosen objective in seconds: eq. (2) plus service time (``total_time``), or the
        latest route finish (``makespan``); each leg uses the vehicle's own speed profile
        (in time, its time at its actual departure).
    lower_bound, q : float
        Certified bound of the chosen objective (never above the optimum) and
        ``objective / lower_bound``.
    paper_lower_bound, paper_q : float
        Extended-Prim ``f^a`` of Algorithm 1 and ``objective / f^a`` (eq. 16).
    runtime_s : float
        Wall time of the assignment algorithm alone (no bounds, no cost matrix).
    iterations : int or None
        GA generations or PyVRP iterations, summed over sub-problems.
    rounds, messages : int or None
        DTAA's synchronous rounds and point-to-point messages.
    objective_kind : {"total_time", "makespan"}
    total_time, makespan : float
        Both objectives of these routes (without prizes), whichever was minimised.
    bound_method : str
        Which bound gave ``lower_bound``: ``"lp_cuts"``, ``"arborescence"``,
        ``"assignment"``, ``"single_route"`` (makespan), ``"exact"`` (the exact solver's
        proof), names joined by ``+`` when capabilities differ, ``"none"`` without demands.
    gap : float
        ``objective / lower_bound - 1`` (0 when both are 0).
    optimal : bool
        True only when proven: the exact solver finished its search, or the objective is
        within :data:`OPTIMAL_TOL` of the certified bound.
    skipped : tuple of int
        Optional targets no route visits, ascending.
    prizes_lost : float
        Their summed prizes (already inside ``objective``).
    """

    algorithm: str
    seed: int
    routes: tuple[tuple[int, ...], ...]
    objective: float
    lower_bound: float
    q: float
    paper_lower_bound: float
    paper_q: float
    runtime_s: float
    iterations: int | None = None
    rounds: int | None = None
    messages: int | None = None
    objective_kind: str = "total_time"
    total_time: float = float("nan")
    makespan: float = float("nan")
    bound_method: str = ""
    gap: float = float("nan")
    optimal: bool = False
    skipped: tuple[int, ...] = ()
    prizes_lost: float = 0.0

    def routes_by_id(self, problem: Problem) -> dict[str, list[str]]:
        """Routes keyed by vehicle id with target ids, e.g. ``{"V1": ["T3", "T1"], "V2": []}``."""
        return {
            problem.vehicle_ids[k]: [problem.target_ids[t] for t in route]
            for k, route in enumerate(self.routes)
        }


def route_time(problem: Problem, k: int, route: Sequence[int]) -> float:
    """Travel time of vehicle ``k`` along ``route`` (global target indices), own profile; in
    time, each leg's from its set-off to its arrival (holds and waits left out)."""
    if len(route) == 0:
        return 0.0
    if problem.time_dependent:
        plan = route_schedule(problem, k, route)
        return float(sum(a - s for a, s in zip(plan.arrivals, plan.set_offs, strict=True)))
    times = problem.times[problem.profiles[k]]
    r = np.asarray(route, dtype=np.int64)
    return float(times[problem.vehicle_node(k), r[0]] + times[r[:-1], r[1:]].sum())


def route_schedule(problem: Problem, k: int, route: Sequence[int]) -> Schedule:
    """Arrivals, waits and finish of vehicle ``k`` along ``route`` (global target indices),
    from its release time (:func:`workers.assignment.schedule.chain`); in time, every leg at
    its actual departure (:func:`workers.assignment.schedule.chain_at`)."""
    times = problem.times[problem.profiles[k]]
    r = np.asarray(route, dtype=np.int64)
    if r.size == 0:
        return chain(float(problem.release[k]), [], [], [], [], 0.0)
    if problem.time_dependent:
        return _schedule_in_time(problem, k, [int(t) for t in r])
    legs = np.concatenate([[times[problem.vehicle_node(k), r[0]]], times[r[:-1], r[1:]]])
    return chain(
        float(problem.release[k]),
        legs,
        problem.service[r],
        problem.earliest[r],
        problem.latest[r],
        float(problem.end_times[k, r[-1]]),
    )


def _schedule_in_time(problem: Problem, k: int, route: list[int]) -> Schedule:
    legs = problem.in_time
    assert legs is not None
    p = int(problem.profiles[k])
    nodes = [problem.vehicle_node(k), *route[:-1]]
    last = route[-1]
    return chain_at(
        float(problem.release[k]),
        len(route),
        lambda i, now: legs.arrive(p, nodes[i], route[i], now),
        problem.service[route],
        problem.earliest[route],
        problem.latest[route],
        lambda now: legs.arrive_end(k, last, now),
        lambda i, now: legs.set_off(p, nodes[i], route[i], now),
        lambda now: legs.end_set_off(k, last, now),
    )


def route_duration(problem: Problem, k: int, route: Sequence[int]) -> float:
    """Travel plus service time (and waits, with time windows; in time, every leg at its
    actual departure) of vehicle ``k`` along
    ``route``, including the final leg to its recovery point; 0 for an empty route (the
    vehicle stays put)."""
    if len(route) == 0:
        return 0.0
    if problem.clocked:
        return route_schedule(problem, k, route).duration
    r = np.asarray(route, dtype=np.int64)
    return (
        route_time(problem, k, route)
        + float(problem.service[r].sum())
        + float(problem.end_times[k, r[-1]])
    )


def total_time(problem: Problem, routes: Sequence[Sequence[int]]) -> float:
    """Eq. (2) extended: the summed durations (travel, waits, service, final legs) of all
    routes."""
    return float(sum(route_duration(problem, k, r) for k, r in enumerate(routes)))


def makespan(problem: Problem, routes: Sequence[Sequence[int]]) -> float:
    """The latest route finish after the mission start (release time plus duration); an empty
    route counts 0. Without release times, the longest route duration."""
    return float(
        max(
            (float(problem.release[k]) + route_duration(problem, k, r)) if len(r) else 0.0
            for k, r in enumerate(routes)
        )
    )


def skipped(problem: Problem, routes: Sequence[Sequence[int]]) -> list[int]:
    """Optional targets (finite prize) no route visits, ascending."""
    seen = {int(t) for r in routes for t in r}
    return [int(t) for t in np.flatnonzero(np.isfinite(problem.prize)) if int(t) not in seen]


def prizes_lost(problem: Problem, routes: Sequence[Sequence[int]]) -> float:
    """The summed prizes of the skipped targets (0 without optional targets)."""
    return float(sum(float(problem.prize[t]) for t in skipped(problem, routes)))


def objective(problem: Problem, routes: Sequence[Sequence[int]]) -> float:
    """The objective ``problem.objective`` names plus the prizes of skipped targets; with no
    constraints, eq. (2) exactly."""
    value = makespan(problem, routes) if problem.objective == "makespan" else None
    if value is None:
        value = total_time(problem, routes)
    if problem.has_prizes:
        value += prizes_lost(problem, routes)
    return value


def ratio(value: float, bound: float) -> float:
    """``value / bound`` with ``0 / 0 = 1`` (an instance without demands is solved optimally)."""
    if bound == 0:
        return 1.0 if value == 0 else float("inf")
    return value / bound


OPTIMAL_TOL = 1e-6
"""Relative tolerance within which an objective equal to its certified bound is optimal."""


def proven_optimal(value: float, bound: float) -> bool:
    """Whether ``value`` is within :data:`OPTIMAL_TOL` of the certified ``bound``."""
    return bool(value <= bound * (1.0 + OPTIMAL_TOL) + 1e-9)


def check_routes(problem: Problem, routes: Sequence[Sequence[int]]) -> None:
    """Check constraints (3)-(4): every demand is served exactly once by a vehicle of its
    capability (an optional target at most once), and no vehicle serves a target twice or one
    without its capability.

    Also checks every route against its vehicle's endurance (to a relative 1e-9, as
    solvers sum legs in their own order) and every visit against its time window.

    Raises
    ------
    AssignmentError
        Naming the first violated demand or route.
    """
    if len(routes) != problem.n_vehicles:
        raise AssignmentError(
            f"{len(routes)} routes for {problem.n_vehicles} vehicles", ("routes",)
        )
    served: dict[tuple[int, str], int] = {}
    for k, route in enumerate(routes):
        cap = problem.capabilities[k]
        if len(set(route)) != len(route):
            raise AssignmentError(
                f"vehicle {problem.vehicle_ids[k]} visits a target twice", ("routes", k)
            )
        for t in route:
            if not 0 <= t < problem.n_targets or cap not in problem.demands[t]:
                raise AssignmentError(
                    f"vehicle {problem.vehicle_ids[k]} ({cap}) visits target {t}, which does "
                    f"not demand {cap!r}",
                    ("routes", k),
                )
            served[(t, cap)] = served.get((t, cap), 0) + 1
        if problem.timed:
            plan = route_schedule(problem, k, route)
            if not plan.feasible:
                t = int(route[plan.late])
                raise AssignmentError(
                    f"vehicle {problem.vehicle_ids[k]} reaches target "
                    f"{problem.target_ids[t]} at {plan.arrivals[plan.late]:.6g} s, after its "
                    f"window closes at {problem.latest[t]:g} s",
                    ("routes", k),
                )
        limit = problem.endurance[k]
        if np.isfinite(limit) and route_duration(problem, k, route) > limit * (1 + 1e-9):
            raise AssignmentError(
                f"vehicle {problem.vehicle_ids[k]}'s route takes "
                f"{route_duration(problem, k, route):.6g} s, beyond its endurance of "
                f"{limit:g} s",
                ("routes", k),
            )
    for t, demand in enumerate(problem.demands):
        for j, cap in enumerate(demand):
            count = served.get((t, cap), 0)
            if count == 0 and np.isfinite(problem.prize[t]):
                continue  # an optional target may be skipped
            if count != 1:
                raise AssignmentError(
                    f"demand {cap!r} of target {problem.target_ids[t]} is served "
                    f"{served.get((t, cap), 0)} times",
                    ("targets", t, "demands", j),
                )
