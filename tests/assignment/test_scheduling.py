"""Time windows, release times and optional targets with prizes: every algorithm against a
brute force on tiny given matrices, schedules recomputed from the routes, certified bounds."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from driftfleet.workers.assignment import Problem, check_routes, solve
from driftfleet.workers.assignment.solution import route_schedule
from driftfleet.workers.errors import AssignmentError, InfeasibleError

from tests.assignment.scheduling_cases import brute_force_scheduled, scheduled_problem

SEEDS = (0, 1, 2, 3, 4)
OBJECTIVES = ("total_time", "makespan")
HGS = {"max_iterations": 400}


def recomputed(problem: Problem, routes) -> float:
    """The objective from the routes' schedules alone, independent of the solvers' sums."""
    plans = [route_schedule(problem, k, r) for k, r in enumerate(routes)]
    for k, (plan, route) in enumerate(zip(plans, routes, strict=True)):
        for i, t in enumerate(route):
            assert plan.arrivals[i] <= problem.latest[t] + 1e-6, (k, t)
            assert plan.starts[i] >= problem.earliest[t] - 1e-9
            assert plan.waits[i] >= 0
        assert plan.duration <= problem.endurance[k] * (1 + 1e-9)
    seen = {t for r in routes for t in r}
    lost = sum(float(problem.prize[t]) for t in range(problem.n_targets) if t not in seen)
    if problem.objective == "makespan":
        value = max((p.finish for p, r in zip(plans, routes, strict=True) if r), default=0.0)
    else:
        value = sum(p.duration for p in plans)
    return value + lost


CASES = [
    pytest.param(seed, objective, id=f"{seed}-{objective}")
    for seed in SEEDS
    for objective in OBJECTIVES
]


@pytest.mark.parametrize(("seed", "objective"), CASES)
def test_exact_equals_brute_force_and_others_are_feasible(seed: int, objective: str) -> None:
    problem = scheduled_problem(seed, objective)
    optimum = brute_force_scheduled(problem)
    exact = solve(problem, "exact")
    assert exact.objective == pytest.approx(optimum, rel=1e-9)
    hgs = solve(problem, "hgs", seed=0, options=HGS)
    assert hgs.objective <= optimum * 1.02 + 1e-9
    for s in (exact, hgs, solve(problem, "dtaa"), solve(problem, "greedy")):
        check_routes(problem, s.routes)
        assert s.objective == pytest.approx(recomputed(problem, s.routes), rel=1e-12)
        assert s.objective >= optimum * (1 - 1e-9)
        assert s.lower_bound <= optimum * (1 + 1e-9)
        lost = sum(problem.prize[t] for t in s.skipped)
        assert s.prizes_lost == pytest.approx(lost)
        assert all(np.isfinite(problem.prize[t]) for t in s.skipped)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_two_capabilities_and_endurance(objective: str) -> None:
    problem = scheduled_problem(6, objective, n=6, m=3, n_caps=2, endurance=5000.0)
    optimum = brute_force_scheduled(problem)
    assert solve(problem, "exact").objective == pytest.approx(optimum, rel=1e-9)
    for algorithm in ("hgs", "dtaa", "greedy"):
        s = solve(problem, algorithm, options=HGS if algorithm == "hgs" else None)
        check_routes(problem, s.routes)
        assert s.objective == pytest.approx(recomputed(problem, s.routes), rel=1e-12)
        assert s.lower_bound <= optimum * (1 + 1e-9)


def tiny(**kwargs) -> Problem:
    # Two targets, one vehicle: start -> T1 100 s, start -> T2 120 s, T1 <-> T2 50 s.
    times = np.array([[0.0, 50.0], [50.0, 0.0], [100.0, 120.0]])
    base = Problem(
        times, ("T1", "T2"), ("V1",), (("A",), ("A",)), ("A",), np.array([0]), np.zeros((1, 2))
    )
    return replace(base, **kwargs)


def test_waits_release_and_makespan_by_hand() -> None:
    # Sets off at 30 s, reaches T1 at 130 s, waits 70 s for 200 s, serves 10 s, reaches T2
    # at 260 s (no wait), serves 5 s: finish 265 s, duration 235 s. The other order waits
    # at T2 until 250 s and lasts 285 s.
    p = tiny(
        earliest=np.array([200.0, 250.0]),
        latest=np.array([300.0, 400.0]),
        release=np.array([30.0]),
        service=np.array([10.0, 5.0]),
    )
    plan = route_schedule(p, 0, [0, 1])
    assert plan.arrivals == (130.0, 260.0) and plan.waits == (70.0, 0.0)
    assert plan.finish == 265.0 and plan.duration == 235.0
    s = solve(p, "exact")
    assert s.routes == ((0, 1),) and s.total_time == 235.0
    assert solve(replace(p, objective="makespan"), "exact").objective == 265.0


def test_prize_turns_infeasible_endurance_into_a_partial_mission() -> None:
    p = tiny(endurance=np.array([120.0]))
    with pytest.raises(InfeasibleError):
        solve(p, "exact")
    partial = tiny(endurance=np.array([120.0]), prize=np.array([math.inf, 500.0]))
    for algorithm in ("exact", "hgs", "dtaa", "greedy"):
        s = solve(partial, algorithm, options=HGS if algorithm == "hgs" else None)
        assert s.routes == ((0,),) and s.skipped == (1,)
        assert s.objective == 100.0 + 500.0 and s.prizes_lost == 500.0


def test_cheap_prize_is_skipped_dear_one_served() -> None:
    cheap = tiny(prize=np.array([math.inf, 10.0]))  # T2 costs 50 s more, worth 10 s
    dear = tiny(prize=np.array([math.inf, 80.0]))
    for algorithm in ("exact", "hgs", "dtaa", "greedy"):
        opts = HGS if algorithm == "hgs" else None
        assert solve(cheap, algorithm, options=opts).skipped == (1,)
        assert solve(dear, algorithm, options=opts).routes == ((0, 1),)


def test_impossible_window_is_named() -> None:
    p = tiny(latest=np.array([math.inf, 110.0]))  # T2 is 120 s away at best
    for algorithm in ("exact", "hgs", "dtaa", "greedy"):
        with pytest.raises(InfeasibleError, match="T2") as err:
            solve(p, algorithm)
        assert err.value.proven and "120 s > 110 s" in err.value.message
        assert err.value.path == ("targets", 1)
    # The same window on an optional target: it is skipped, not an error.
    optional = tiny(latest=np.array([math.inf, 110.0]), prize=np.array([math.inf, 1.0]))
    assert solve(optional, "exact").skipped == (1,)


def test_window_orders_the_route() -> None:
    # T2 must be reached by 130 s: only start -> T2 -> T1 works, though it is the longer.
    p = tiny(latest=np.array([math.inf, 130.0]))
    for algorithm in ("exact", "hgs", "dtaa"):
        s = solve(p, algorithm, options=HGS if algorithm == "hgs" else None)
        assert s.routes == ((1, 0),), algorithm
    # Greedy only appends: nearest T1 first, after which T2's window has closed. It says so,
    # without claiming that no schedule exists.
    with pytest.raises(InfeasibleError, match="T2") as err:
        solve(p, "greedy")
    assert not err.value.proven


def test_ga_refuses_naming_the_field() -> None:
    for kwargs, name in (
        ({"latest": np.array([math.inf, 500.0])}, "time_window (target T2)"),
        ({"prize": np.array([3.0, math.inf])}, "prize (target T1)"),
        ({"release": np.array([5.0])}, "available_from (vehicle V1)"),
    ):
        with pytest.raises(
            AssignmentError, match=name.replace("(", r"\(").replace(")", r"\)")
        ) as err:
            solve(tiny(**kwargs), "ga")
        assert err.value.path == ("algorithm",)


@pytest.mark.parametrize(
    ("kwargs", "path"),
    [
        (
            {"earliest": np.array([10.0, 0.0]), "latest": np.array([5.0, 1.0])},
            ("targets", 0, "time_window"),
        ),
        ({"prize": np.array([-1.0, math.inf])}, ("targets", 0, "prize")),
        ({"release": np.array([-1.0])}, ("vehicles", 0, "available_from")),
    ],
)
def test_problem_rejects_bad_schedule_fields(kwargs, path) -> None:
    with pytest.raises(AssignmentError) as err:
        tiny(**kwargs)
    assert err.value.path == path


def test_prize_needs_a_single_demand() -> None:
    times = np.zeros((1, 3, 1))
    with pytest.raises(AssignmentError) as err:
        Problem(
            times,
            ("T1",),
            ("V1", "V2"),
            (("A", "B"),),
            ("A", "B"),
            np.array([0, 0]),
            np.zeros((2, 2)),
            prize=np.array([5.0]),
        )
    assert err.value.path == ("targets", 0, "prize")


def test_deterministic() -> None:
    p = scheduled_problem(2, "makespan")
    a, b = (solve(p, "hgs", seed=4, options=HGS) for _ in range(2))
    assert a.routes == b.routes and a.objective == b.objective


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_bound_does_not_assume_every_target_is_visited(objective: str) -> None:
    # Both targets optional and cheap: the optimum skips them (objective 2 s), and a bound
    # assuming visits (at least 150 s of travel) would exceed it.
    p = tiny(prize=np.array([1.0, 1.0]), objective=objective)
    s = solve(p, "exact")
    assert s.objective == 2.0 and s.skipped == (0, 1)
    assert 0.0 <= s.lower_bound <= 2.0


def test_window_narrower_than_pyvrp_units() -> None:
    # earliest == latest at a non-integer number of PyVRP's units: still served, on time.
    p = tiny(earliest=np.array([100.3333333, 0.0]), latest=np.array([100.3333333, math.inf]))
    for algorithm in ("exact", "hgs", "dtaa", "greedy"):
        s = solve(p, algorithm, options=HGS if algorithm == "hgs" else None)
        check_routes(p, s.routes)
        assert s.routes == ((0, 1),) and s.objective == pytest.approx(150.3333333)
