"""Assignment in time: leg functions (interpolation, holding station, FIFO), every algorithm
chaining its legs at their actual departures, the exact programme against a brute force, the
bound below it, and a single departure giving the frozen problem's results."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest
from driftfleet.workers.assignment import (
    LegFunctions,
    Problem,
    check_routes,
    objective,
    route_duration,
    solve,
)
from driftfleet.workers.assignment.ga import fitness_in_time
from driftfleet.workers.assignment.solution import route_schedule
from driftfleet.workers.assignment.split import split, sub_costs
from driftfleet.workers.errors import AssignmentError, InfeasibleError
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.assignment.instances import random_problem
from tests.assignment.scheduling_cases import brute_force_scheduled, scheduled_problem
from tests.assignment.time_cases import (
    brute_force_in_time,
    in_time,
    oracle_arrival,
    oracle_objective,
    per_source,
)

HGS = {"max_iterations": 300}
HEURISTICS = ("dtaa", "greedy", "hgs")
OBJECTIVES = ("total_time", "makespan")


def options(algorithm: str) -> dict | None:
    return HGS if algorithm == "hgs" else {"generations": 60} if algorithm == "ga" else None


def one_leg(samples: list[float], departures: list[float]) -> LegFunctions:
    # One target, one vehicle: the leg start -> T1 sampled as given.
    times = np.zeros((len(departures), 1, 2, 1))
    times[:, 0, 1, 0] = samples
    return LegFunctions(np.array(departures), times, np.zeros((len(departures), 1, 1)))


# --- Leg functions -------------------------------------------------------------------------


def test_interpolation_held_outside_by_hand() -> None:
    legs = one_leg([100.0, 40.0], [0.0, 200.0])  # t + tau(t) = 100 + 0.7 t, increasing
    assert legs.leg(0, 1, 0, -50.0) == 100.0  # held before the first sample
    assert legs.leg(0, 1, 0, 100.0) == 70.0  # halfway
    assert legs.leg(0, 1, 0, 500.0) == 40.0  # held after the last
    assert legs.lower().tolist() == [[[0.0], [40.0]]]
    assert legs.set_off(0, 1, 0, 100.0) == 100.0  # no hold pays


def test_holding_station_for_a_better_current() -> None:
    # 1000 s at t = 0, 10 s from t = 100: leaving at 0 the vehicle does better to wait.
    legs = one_leg([1000.0, 10.0], [0.0, 100.0])
    assert legs.arrive(0, 1, 0, 0.0) == 110.0 and legs.set_off(0, 1, 0, 0.0) == 100.0
    assert legs.leg(0, 1, 0, 50.0) == 60.0
    problem = Problem(
        legs.lower(), ("T1",), ("V1",), (("A",),), ("A",), np.array([0]), np.zeros((1, 2)),
        in_time=legs,
    )  # fmt: skip
    # One departure sample would be frozen; two make it time dependent.
    assert problem.time_dependent and problem.scheduled
    plan = route_schedule(problem, 0, [0])
    assert plan.set_offs == (100.0,) and plan.arrivals == (110.0,) and plan.duration == 110.0
    for algorithm in ("exact", *HEURISTICS, "ga"):
        s = solve(problem, algorithm, options=options(algorithm))
        assert s.routes == ((0,),) and s.objective == 110.0, algorithm


def test_unreachable_sample_blocks_its_neighbourhood_but_a_later_one_serves() -> None:
    legs = one_leg([math.inf, 50.0], [0.0, 100.0])
    assert legs.arrive(0, 1, 0, 0.0) == 150.0  # hold until the reachable sample
    assert legs.arrive(0, 1, 0, 100.0) == 150.0
    legs = one_leg([50.0, math.inf], [0.0, 100.0])
    assert legs.arrive(0, 1, 0, 0.0) == 50.0
    assert legs.arrive(0, 1, 0, 1.0) == math.inf  # next to the unreachable sample


leg_samples = st.integers(1, 5).flatmap(
    lambda j: st.tuples(
        st.lists(st.floats(0.0, 400.0), min_size=j, max_size=j, unique=True).map(sorted),
        st.lists(st.one_of(st.floats(0.0, 1000.0), st.just(math.inf)), min_size=j, max_size=j),
    )
)


@settings(max_examples=200, deadline=None)
@given(leg_samples, st.lists(st.floats(-100.0, 800.0), min_size=2, max_size=6))
def test_fifo_arrival_is_non_decreasing_and_never_beats_the_lower_envelope(sampled, ready) -> None:
    departures, samples = sampled
    legs = one_leg(samples, departures)
    lower = float(legs.lower()[0, 1, 0])
    ready = sorted(ready)
    arrive = [legs.arrive(0, 1, 0, t) for t in ready]
    assert all(a <= b for a, b in itertools.pairwise(arrive))  # FIFO
    for t, a in zip(ready, arrive, strict=True):
        assert a - t >= lower * (1 - 1e-12) - 1e-9  # no faster than the least sample
        assert legs.arrival(0, 1, 0, np.array([t]))[0] == a  # vector and scalar agree
        if all(np.isfinite(samples)):
            assert a == pytest.approx(oracle_arrival(np.array(departures), np.array(samples), t))
        off = legs.set_off(0, 1, 0, t)
        assert t <= off <= max(t, departures[-1])


@pytest.mark.parametrize(
    ("kwargs", "path"),
    [
        ({"departures": np.array([0.0, 0.0])}, ("in_time", "departures", 1)),
        ({"departures": np.array([])}, ("in_time", "departures")),
        ({"times": -np.ones((2, 1, 2, 1))}, ("in_time", "times", 0, 0, 0, 0)),
        ({"times": np.ones((2, 1, 2, 1))}, ("in_time", "times", 0, 0, 0, 0)),  # diagonal
        ({"times": np.zeros((3, 1, 2, 1))}, ("in_time", "times")),
        ({"end_times": np.zeros((2, 2, 1))}, ("in_time", "end_times")),
        ({"end_times": np.full((2, 1, 1), np.nan)}, ("in_time", "end_times", 0, 0, 0)),
    ],
)
def test_leg_functions_reject_bad_input(kwargs, path) -> None:
    good = {
        "departures": np.array([0.0, 10.0]),
        "times": np.zeros((2, 1, 2, 1)),
        "end_times": np.zeros((2, 1, 1)),
    }
    with pytest.raises(AssignmentError) as err:
        LegFunctions(**{**good, **kwargs})
    assert err.value.path == path


def test_problem_checks_its_static_times_are_the_lower_envelope() -> None:
    legs = one_leg([100.0, 40.0], [0.0, 200.0])
    args = (("T1",), ("V1",), (("A",),), ("A",), np.array([0]), np.zeros((1, 2)))
    with pytest.raises(AssignmentError) as err:
        Problem(legs.times[0], *args, in_time=legs)
    assert err.value.path == ("cost_matrix", "times")
    with pytest.raises(AssignmentError) as err:
        Problem(legs.lower(), *args, end_times=np.ones((1, 1)), in_time=legs)
    assert err.value.path == ("vehicles",)
    two_profiles = LegFunctions(legs.departures, np.repeat(legs.times, 2, axis=1), legs.end_times)
    with pytest.raises(AssignmentError) as err:
        Problem(legs.lower(), *args, in_time=two_profiles)
    assert err.value.path == ("in_time",)
    p = Problem(legs.lower(), *args, in_time=legs)
    assert p.end_times.tolist() == [[0.0]]  # defaults to the lower envelope of the end legs


# --- Hand-checkable orders and assignments that depend on the time -------------------------


def two_targets(release: float) -> Problem:
    # Start -> A, start -> B and B -> A take 100 s; A -> B takes 500 s leaving at 0, 20 s
    # leaving at 1000 (linear between, so no hold pays before 1000).
    departures = np.array([0.0, 1000.0])
    times = np.zeros((2, 1, 3, 2))
    times[:, 0, 2, :] = 100.0
    times[:, 0, 1, 0] = 100.0
    times[:, 0, 0, 1] = [500.0, 20.0]
    legs = LegFunctions(departures, times, np.zeros((2, 1, 2)))
    return Problem(
        legs.lower(), ("A", "B"), ("V1",), (("C",), ("C",)), ("C",), np.array([0]),
        np.zeros((1, 2)), release=np.array([release]), in_time=legs,
    )  # fmt: skip


@pytest.mark.parametrize("objective_kind", OBJECTIVES)
def test_best_order_depends_on_the_departure(objective_kind: str) -> None:
    # Early (release 0): A first pays A -> B at 500 - 0.48 * 100 = 452 s, so B, A (200 s).
    # Late (release 900): A at 1000, then A -> B in 20 s: 120 s, B first 200 s.
    early = replace(two_targets(0.0), objective=objective_kind)
    late = replace(two_targets(900.0), objective=objective_kind)
    assert route_duration(early, 0, [0, 1]) == pytest.approx(552.0)
    assert route_duration(late, 0, [0, 1]) == 120.0
    for algorithm in ("exact", "dtaa", "hgs"):
        e = solve(early, algorithm, options=options(algorithm))
        assert e.routes == ((1, 0),) and e.objective == 200.0, algorithm
        lt = solve(late, algorithm, options=options(algorithm))
        assert lt.routes == ((0, 1),), algorithm
        assert lt.objective == (120.0 if objective_kind == "total_time" else 1020.0)
    # Greedy appends the nearest first (A and B tie at 100 s, A is first): right only late.
    assert solve(early, "greedy").routes == ((0, 1),)
    assert solve(late, "greedy").routes == ((0, 1),)


def test_assignment_depends_on_the_launch_time() -> None:
    # V2 launches at 500 s, when its leg to C (1000 s at t = 0, 50 s from t = 600) is
    # quick: it holds station until 600 and arrives at 650 (150 s). V1 takes A (100 s).
    # Frozen at the first sample, V1 would take both (800 s against 1100 s).
    departures = np.array([0.0, 600.0])
    times = np.zeros((2, 1, 4, 2))
    times[:, 0, 2, :] = [100.0, 800.0]  # V1's start -> A, C
    times[:, 0, 3, 0] = 1000.0  # V2's start -> A
    times[:, 0, 3, 1] = [1000.0, 50.0]  # V2's start -> C
    times[:, 0, 0, 1] = 700.0
    times[:, 0, 1, 0] = 1000.0
    legs = LegFunctions(departures, times, np.zeros((2, 2, 2)))
    p = Problem(
        legs.lower(), ("A", "C"), ("V1", "V2"), (("X",), ("X",)), ("X",) * 2,
        np.array([0, 0]), np.zeros((2, 2)), release=np.array([0.0, 500.0]), in_time=legs,
    )  # fmt: skip
    for algorithm in ("exact", *HEURISTICS):
        s = solve(p, algorithm, options=options(algorithm))
        assert s.routes == ((0,), (1,)) and s.objective == 250.0, algorithm
    frozen = replace(p, times=times[0], in_time=None, release=None)
    assert solve(frozen, "exact").routes == ((0, 1), ())


# --- Every algorithm against the brute force, re-chained in time ---------------------------


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.integers(0, 2**31 - 1),
    st.integers(2, 5),
    st.integers(1, 2),
    st.sampled_from(OBJECTIVES),
    st.floats(0.0, 0.6),
    st.integers(1, 6),
)
def test_exact_equals_brute_force_in_time(seed, n, m, objective_kind, amplitude, samples):
    base = replace(
        scheduled_problem(seed % 1000, objective_kind, n=n, m=m), objective=objective_kind
    )
    departures = np.sort(np.random.default_rng(seed).uniform(0, 3000, samples))
    departures = np.unique(departures)
    p = in_time(base, departures, seed=seed, amplitude=amplitude, end=seed % 2 == 0)
    optimum = brute_force_in_time(p)
    if optimum == math.inf:  # no order meets the windows in this current: exact proves it
        with pytest.raises(InfeasibleError):
            solve(p, "exact")
        return
    s = solve(p, "exact")
    assert s.objective == pytest.approx(optimum, rel=1e-9)
    assert s.objective == pytest.approx(oracle_objective(p, s.routes), rel=1e-9)
    assert s.lower_bound <= optimum * (1 + 1e-9)


CASES = [
    pytest.param(seed, objective_kind, id=f"{seed}-{objective_kind}")
    for seed in range(5)
    for objective_kind in OBJECTIVES
]


@pytest.mark.parametrize(("seed", "objective_kind"), CASES)
def test_every_algorithm_chains_in_time(seed: int, objective_kind: str) -> None:
    # Windows, waits, service, prizes, launch times, recovery points and an endurance, all in
    # a current that varies in time.
    base = scheduled_problem(seed, objective_kind, n=6, m=2, endurance=6000.0)
    p = in_time(base, seed=seed, end=True)
    assert p.time_dependent
    optimum = brute_force_scheduled(p)  # every order, chained in time by route_schedule
    exact = solve(p, "exact")
    assert exact.objective == pytest.approx(optimum, rel=1e-9)
    assert exact.optimal
    for algorithm in ("exact", *HEURISTICS):
        s = solve(p, algorithm, options=options(algorithm))
        check_routes(p, s.routes)
        assert s.objective == objective(p, s.routes)
        assert s.objective == pytest.approx(oracle_objective(p, s.routes), rel=1e-9)
        assert s.lower_bound <= optimum * (1 + 1e-9) <= s.objective * (1 + 2e-9)
        assert s.prizes_lost == pytest.approx(sum(p.prize[t] for t in s.skipped))
    hgs = solve(p, "hgs", options=HGS)
    assert hgs.objective <= 1.15 * optimum


@pytest.mark.parametrize(
    ("seed", "objective_kind"), [(2, "total_time"), (3, "total_time"), (3, "makespan")]
)
def test_a_binding_endurance_in_time(seed: int, objective_kind: str) -> None:
    # An endurance of 2000 s changes these optima (measured in time): the longest route in
    # time, waits and holds included, must fit.
    free = in_time(scheduled_problem(seed, objective_kind, n=6, m=2), seed=seed, end=True)
    p = in_time(
        scheduled_problem(seed, objective_kind, n=6, m=2, endurance=2000.0), seed=seed, end=True
    )
    optimum = brute_force_scheduled(p)
    assert optimum > brute_force_scheduled(free) * (1 + 1e-6)
    assert solve(p, "exact").objective == pytest.approx(optimum, rel=1e-9)
    for algorithm in HEURISTICS:
        try:
            s = solve(p, algorithm, options=options(algorithm))
        except InfeasibleError as err:
            assert not err.proven  # a heuristic may miss it, never claim none exists
            continue
        check_routes(p, s.routes)
        assert all(route_duration(p, k, r) <= 2000.0 * (1 + 1e-9) for k, r in enumerate(s.routes))
        assert s.objective == pytest.approx(oracle_objective(p, s.routes), rel=1e-9)
        assert s.objective >= optimum * (1 - 1e-9)


def test_no_plan_fits_a_short_endurance_in_time() -> None:
    p = in_time(scheduled_problem(0, "total_time", n=6, m=2, endurance=2000.0), seed=0, end=True)
    with pytest.raises(InfeasibleError) as err:
        solve(p, "exact")
    assert err.value.proven


@pytest.mark.parametrize("seed", range(3))
def test_ga_scores_in_time(seed: int) -> None:
    p = in_time(random_problem(6, 2, 1, seed=seed, multi_demand=0.0), seed=seed)
    s = solve(p, "ga", seed=1, options={"generations": 80})
    assert s.objective == pytest.approx(oracle_objective(p, s.routes), rel=1e-9)
    optimum = brute_force_in_time(p)
    assert optimum * (1 - 1e-9) <= s.objective <= 1.3 * optimum
    with pytest.raises(AssignmentError, match="time_window") as err:
        solve(replace(p, latest=np.full(6, 1e6)), "ga")
    assert err.value.path == ("algorithm",)


@pytest.mark.parametrize("m", [1, 3])
def test_ga_fitness_is_the_chained_total(m: int) -> None:
    p = in_time(random_problem(5, m, 1, seed=m, multi_demand=0.0), seed=m)
    costs = sub_costs(p, split(p)[0])
    pop = np.argsort(np.random.default_rng(m).random((30, 5 + m - 1)), axis=1)
    for chromosome, fit in zip(pop, fitness_in_time(pop, costs), strict=True):
        routes: list[list[int]] = [[] for _ in range(m)]
        v = 0
        for gene in chromosome:
            if gene >= 5:
                v += 1
            else:
                routes[v].append(int(gene))
        total = sum(costs.route_duration(k, r) for k, r in enumerate(routes))
        assert fit == pytest.approx(total, rel=1e-12)


def test_exact_refuses_beyond_its_programme_in_time() -> None:
    p = in_time(random_problem(15, 2, 1, seed=0, multi_demand=0.0), np.array([0.0, 500.0]))
    with pytest.raises(AssignmentError, match="at most 14 targets") as err:
        solve(p, "exact")
    assert err.value.path == ("algorithm",)


# --- Frozen limits: one departure, or functions constant in time ---------------------------


@pytest.mark.parametrize("scheduled", [False, True])
def test_one_departure_is_the_frozen_problem(scheduled: bool) -> None:
    base = (
        scheduled_problem(3, "total_time", n=6, m=2)
        if scheduled
        else random_problem(6, 2, 1, seed=3, multi_demand=0.0)
    )
    legs = LegFunctions(np.array([120.0]), base.times[None], base.end_times[None])
    p = replace(base, in_time=legs)
    assert not p.time_dependent
    for algorithm in ("exact", *HEURISTICS, "ga"):
        if algorithm == "ga" and scheduled:
            continue
        a = solve(p, algorithm, seed=2, options=options(algorithm))
        b = solve(base, algorithm, seed=2, options=options(algorithm))
        assert a.routes == b.routes and a.objective == b.objective, algorithm


@pytest.mark.parametrize("objective_kind", OBJECTIVES)
def test_constant_functions_give_the_frozen_schedules(objective_kind: str) -> None:
    # Two identical samples: the in-time code paths (chains, DP, bids) compute the very same
    # floats as the frozen ones.
    base = scheduled_problem(1, objective_kind, n=6, m=2)
    legs = LegFunctions(
        np.array([0.0, 900.0]),
        np.stack([base.times, base.times]),
        np.stack([base.end_times, base.end_times]),
    )
    p = replace(base, in_time=legs)
    assert p.time_dependent
    for algorithm in ("exact", "dtaa", "greedy"):
        a, b = solve(p, algorithm), solve(base, algorithm)
        assert a.routes == b.routes and a.objective == b.objective, algorithm
    assert solve(p, "hgs", options=HGS).objective <= solve(base, "hgs", options=HGS).objective


def test_deterministic_in_time() -> None:
    p = in_time(scheduled_problem(2, "makespan", n=6, m=2), seed=2)
    a, b = (solve(p, "hgs", seed=4, options=HGS) for _ in range(2))
    assert a.routes == b.routes and a.objective == b.objective


# --- Departures per source -------------------------------------------------------------------


def test_shared_departures_per_source_give_the_same_floats() -> None:
    base = in_time(scheduled_problem(1, "total_time", n=5, m=2), seed=1, end=True)
    legs = base.in_time
    rows = np.broadcast_to(legs.departures, (legs.times.shape[2], legs.departures.size))
    same = LegFunctions(rows.copy(), legs.times, legs.end_times)
    t = np.linspace(-100.0, 4000.0, 57)
    for p_, i, j in [(0, 0, 1), (0, 5, 3), (0, 6, 4)]:
        np.testing.assert_array_equal(same.arrival(p_, i, j, t), legs.arrival(p_, i, j, t))
        assert [same.arrive(p_, i, j, x) for x in t] == [legs.arrive(p_, i, j, x) for x in t]
        assert [same.set_off(p_, i, j, x) for x in t] == [legs.set_off(p_, i, j, x) for x in t]
    np.testing.assert_array_equal(same.end_arrival(1, 2, t), legs.end_arrival(1, 2, t))
    p = replace(base, in_time=same)
    for algorithm in ("exact", "dtaa", "greedy"):
        assert solve(p, algorithm).routes == solve(base, algorithm).routes


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.sampled_from(OBJECTIVES))
def test_exact_equals_brute_force_with_departures_per_source(seed, objective_kind) -> None:
    base = replace(
        scheduled_problem(seed % 1000, objective_kind, n=4, m=2), objective=objective_kind
    )
    p = per_source(in_time(base, seed=seed, end=seed % 2 == 0), seed=seed)
    assert p.in_time.per_source
    optimum = brute_force_in_time(p)
    if optimum == math.inf:
        with pytest.raises(InfeasibleError):
            solve(p, "exact")
        return
    s = solve(p, "exact")
    assert s.objective == pytest.approx(optimum, rel=1e-9)
    for algorithm in ("exact", *HEURISTICS):
        try:
            got = solve(p, algorithm, options=options(algorithm))
        except InfeasibleError:
            assert algorithm != "exact"  # a heuristic may miss the windows; exact may not
            continue
        assert got.objective == pytest.approx(oracle_objective(p, got.routes), rel=1e-9)
        assert got.lower_bound <= optimum * (1 + 1e-9) <= got.objective * (1 + 2e-9)
