"""The LP bound with cuts and pricing, and the branch-and-cut exact solver (issue 21)."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from driftfleet.workers.assignment import ALGORITHMS, Problem, lower_bound, solve
from driftfleet.workers.assignment.bounds import assignment_bound, best_bound
from driftfleet.workers.assignment.branch_cut import branch_and_cut
from driftfleet.workers.assignment.exact import exact_routes
from driftfleet.workers.assignment.lp_bound import lp_bound
from driftfleet.workers.assignment.split import split, sub_costs
from driftfleet.workers.errors import AssignmentError, MissionError
from hypothesis import given, settings

from tests.assignment.brute import brute_force_mission
from tests.assignment.instances import random_problem
from tests.assignment.strategies import problems

FAST = {"hgs": {"max_iterations": 100}, "ga": {"generations": 10}}


def variant(problem: Problem, kind: str, seed: int) -> Problem:
    """``problem`` with service times, recovery points (one per vehicle, or one shared) or
    the makespan objective."""
    rng = np.random.default_rng(seed)
    n, m = problem.n_targets, problem.n_vehicles
    if kind == "service":
        return replace(problem, service=rng.uniform(0, 200, n))
    if kind == "recovery":
        return replace(problem, end_times=rng.uniform(50, 500, (m, n)))
    if kind == "shared_end":
        return replace(problem, end_times=np.tile(rng.uniform(50, 500, n), (m, 1)))
    if kind == "makespan":
        return replace(problem, service=rng.uniform(0, 100, n), objective="makespan")
    return problem


@pytest.mark.parametrize("kind", ["plain", "service", "recovery", "shared_end", "makespan"])
@pytest.mark.parametrize("seed", range(4))
def test_bound_and_exact_against_brute_force(kind: str, seed: int) -> None:
    base = random_problem(6, 3, n_caps=1 + seed % 2, seed=seed, speeds=(1.0, 1.4)[: 1 + seed % 2])
    problem = variant(base, kind, seed)
    optimum = brute_force_mission(problem)
    assert lower_bound(problem) <= optimum * (1 + 1e-12)
    exact = solve(problem, "exact")
    assert exact.objective == pytest.approx(optimum, rel=1e-12)
    assert exact.optimal and exact.lower_bound <= optimum * (1 + 1e-12)
    for s in (exact, solve(problem, "greedy")):
        assert s.gap == pytest.approx(s.objective / s.lower_bound - 1)


@pytest.mark.parametrize("kind", ["plain", "service", "shared_end", "recovery", "speeds"])
@pytest.mark.parametrize("seed", range(5))
def test_branch_and_cut_equals_held_karp(kind: str, seed: int) -> None:
    # The path-cover model with one flow commodity per (profile, recovery point) is exact,
    # so the MIP must find the optimum of the Held-Karp search (itself checked against brute
    # force elsewhere), with heterogeneous speeds and per-vehicle recovery points too.
    speeds = (1.0, 1.6) if kind == "speeds" else (1.0,)
    problem = variant(random_problem(9, 3, seed=seed, speeds=speeds), kind, seed)
    costs = sub_costs(problem, split(problem)[0])
    _, optimum = exact_routes(costs)
    for incumbent in (None, [list(range(9)), [], []]):
        result = branch_and_cut(costs, incumbent, time_limit=30)
        assert result.optimal
        assert result.value == pytest.approx(optimum, rel=1e-9)
        assert sorted(t for r in result.routes for t in r) == list(range(9))
        assert result.bound <= result.value * (1 + 1e-12)


def two_clusters() -> Problem:
    # One vehicle at the origin; targets 0 and 1 next to it, targets 2 and 3 far away and
    # 1 s apart. The assignment relaxation closes the subtour 2 -> 3 -> 2 (2 s) instead of
    # travelling out to them; a cut "{2, 3} is entered from outside" forbids that.
    far = 1000.0
    times = np.array(
        [
            [0.0, 5.0, far, far],
            [5.0, 0.0, far, far],
            [far, far, 0.0, 1.0],
            [far, far, 1.0, 0.0],
            [3.0, 4.0, far + 2, far + 2],  # the vehicle's start
        ]
    )
    return Problem(
        times[None],
        ("A", "B", "C", "D"),
        ("V",),
        (("x",),) * 4,
        ("x",),
        np.array([0]),
        np.zeros((1, 2)),
    )


def test_lp_needs_cuts_where_the_assignment_relaxation_has_subtours() -> None:
    problem = two_clusters()
    costs = sub_costs(problem, split(problem)[0])
    optimum = brute_force_mission(problem)  # 3 + 5 + 1000 + 1
    lp = lp_bound(costs)
    assert lp is not None and lp.converged
    assert len(lp.cuts) >= 1
    assert assignment_bound(costs) == pytest.approx(3 + 5 + 1 + 1)  # two subtours' worth
    assert lp.value == pytest.approx(optimum, rel=1e-7)
    assert lp.value <= optimum
    assert best_bound([costs], "total_time")[1] == "lp_cuts"
    assert solve(problem, "greedy").bound_method == "lp_cuts"


def test_pricing_adds_arcs_and_reaches_the_full_lp() -> None:
    problem = random_problem(30, 3, seed=7)
    costs = sub_costs(problem, split(problem)[0])
    sparse = lp_bound(costs, neighbours=1)
    full = lp_bound(costs, neighbours=30)
    assert sparse is not None and full is not None
    assert sparse.priced > 0 and full.priced == 0
    assert sparse.converged and full.converged
    assert sparse.value == pytest.approx(full.value, rel=1e-7)
    # Certified: the Lagrangian less its margin never exceeds what HiGHS reports.
    for lp in (sparse, full):
        assert lp.value <= lp.lp_value
        assert lp.value >= lp.lp_value * (1 - 1e-6)


def test_lp_bound_beats_the_old_bounds_on_a_drift_mission() -> None:
    problem = random_problem(40, 4, seed=3)
    costs = sub_costs(problem, split(problem)[0])
    lp = lp_bound(costs)
    assert lp is not None and lp.converged
    exact = solve(problem, "exact", options={"time_limit": 10})  # branch-and-cut, 40 targets
    assert exact.optimal and exact.bound_method == "exact"
    assert lp.value <= exact.objective
    assert exact.objective / lp.value < 1.03
    assert exact.objective / assignment_bound(costs) > exact.objective / lp.value


def test_exact_proves_a_40_target_mission_and_heuristics_report_their_gap() -> None:
    problem = random_problem(40, 4, seed=1)
    exact = solve(problem, "exact", options={"time_limit": 30})
    hgs = solve(problem, "hgs", seed=1, options={"max_iterations": 500})
    assert exact.optimal and exact.gap <= 1e-6
    assert exact.objective <= hgs.objective * (1 + 1e-12)
    assert hgs.lower_bound <= exact.objective * (1 + 1e-12)
    assert hgs.gap == pytest.approx(hgs.objective / hgs.lower_bound - 1)
    assert hgs.optimal == (hgs.objective <= hgs.lower_bound * (1 + 1e-6) + 1e-9)


def test_exact_past_its_time_limit_returns_its_best_unproven() -> None:
    problem = random_problem(80, 6, seed=2)
    t0 = time.perf_counter()
    s = solve(problem, "exact", options={"time_limit": 0.02})
    assert time.perf_counter() - t0 < 15
    assert sorted(t for r in s.routes for t in r) == list(range(80))
    assert s.lower_bound <= s.objective
    if not s.optimal:
        assert s.bound_method != "exact"


def test_exact_refuses_what_only_held_karp_models_beyond_its_size() -> None:
    base = random_problem(16, 3, seed=0)
    with pytest.raises(AssignmentError, match="endurance") as err:
        solve(replace(base, endurance=np.full(3, 1e6)), "exact")
    assert err.value.path == ("algorithm",)
    with pytest.raises(AssignmentError, match="objective makespan"):
        solve(replace(base, objective="makespan"), "exact")
    with pytest.raises(AssignmentError) as err:
        solve(base, "exact", options={"time_limit": -1})
    assert err.value.path == ("options", "time_limit")


def test_exact_proves_heterogeneous_speeds_and_recovery_points_beyond_held_karp() -> None:
    problem = random_problem(24, 4, seed=5, speeds=(1.0, 1.5))
    assert len(set(problem.profiles.tolist())) == 2
    problem = replace(problem, end_times=np.random.default_rng(5).uniform(50, 400, (4, 24)))
    exact = solve(problem, "exact", seed=1, options={"time_limit": 30})
    hgs = solve(problem, "hgs", seed=1, options={"max_iterations": 1000})
    assert exact.optimal and exact.bound_method == "exact"
    assert exact.objective <= hgs.objective * (1 + 1e-12)
    assert hgs.lower_bound <= exact.objective * (1 + 1e-12)


@settings(max_examples=25, deadline=None)
@given(problems(max_targets=7))
def test_bound_never_exceeds_any_algorithm(problem: Problem) -> None:
    bound = lower_bound(problem)
    for algorithm in ALGORITHMS:
        s = solve(problem, algorithm, seed=0, options=FAST.get(algorithm))
        assert bound <= s.objective * (1 + 1e-12) + 1e-9, algorithm
        assert s.lower_bound <= s.objective * (1 + 1e-12) + 1e-9, algorithm


@pytest.mark.parametrize("seed", range(40))
def test_bounds_on_given_matrices_without_triangle_inequality(seed: int) -> None:
    # Random given times with missing legs and detours quicker than direct legs, two
    # profiles, service, recovery points, both objectives: the bound stays below the brute
    # force optimum (a single-target route is no bound here), and exact equals it.
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 6)), int(rng.integers(1, 4))
    times = rng.uniform(1, 100, (2, n + m, n))
    times[rng.random(times.shape) < 0.3] = np.inf
    for p in range(2):
        np.fill_diagonal(times[p, :n, :n], 0)
    try:
        problem = Problem(
            times,
            tuple(f"T{i}" for i in range(n)),
            tuple(f"V{k}" for k in range(m)),
            (("a",),) * n,
            ("a",) * m,
            rng.integers(0, 2, m),
            np.zeros((m, 2)),
            service=rng.uniform(0, 30, n) if seed % 3 == 0 else None,
            end_times=rng.uniform(0, 50, (m, n)) if seed % 2 else None,
            objective="makespan" if seed % 4 < 2 else "total_time",
        )
        optimum = brute_force_mission(problem)
    except MissionError:  # a target no vehicle reaches: refused before any bound
        return
    assert lower_bound(problem) <= optimum * (1 + 1e-12) + 1e-9
    if np.isfinite(optimum):
        assert solve(problem, "exact").objective == pytest.approx(optimum, rel=1e-12)
