"""All algorithms: ground truth, ordering of results, determinism, options and progress."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from driftfleet.workers.assignment import ALGORITHMS, Problem, check_routes, solve
from driftfleet.workers.errors import AssignmentError
from hypothesis import HealthCheck, given, settings

from tests.assignment.brute import brute_force
from tests.assignment.instances import random_problem
from tests.assignment.strategies import problems

FAST = {
    "hgs": {"max_iterations": 200},
    "ga": {"generations": 40},
}
HEURISTICS = ("dtaa", "ga", "greedy", "hgs")


@pytest.mark.parametrize("seed", range(8))
def test_exact_equals_brute_force(seed):
    problem = random_problem(6, 3, n_caps=2, seed=seed, speeds=(1.0, 1.4))
    assert solve(problem, "exact").objective == pytest.approx(brute_force(problem))


@pytest.mark.parametrize("seed", range(6))
def test_lower_bound_exact_and_heuristics_are_ordered(seed):
    problem = random_problem(9, 3, n_caps=2, seed=seed)
    exact = solve(problem, "exact")
    assert exact.lower_bound <= exact.objective + 1e-9
    for algorithm in HEURISTICS:
        sol = solve(problem, algorithm, seed=seed, options=FAST.get(algorithm))
        assert sol.objective >= exact.objective - 1e-6, algorithm
        assert sol.lower_bound <= exact.lower_bound + 1e-9  # exact adds its proof
        assert sol.q == pytest.approx(sol.objective / sol.lower_bound)
        assert sol.paper_q == pytest.approx(sol.objective / sol.paper_lower_bound)


def test_hgs_finds_the_optimum_of_a_small_instance():
    problem = random_problem(10, 3, seed=5)
    exact = solve(problem, "exact").objective
    assert solve(problem, "hgs", options={"max_iterations": 2000}).objective == pytest.approx(exact)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problems(max_targets=7))
def test_every_algorithm_returns_feasible_routes_with_the_right_objective(problem):
    for algorithm in ALGORITHMS:
        sol = solve(problem, algorithm, options=FAST.get(algorithm))
        check_routes(problem, sol.routes)  # each demand once, by its capability, no repeats
        for k, route in enumerate(sol.routes):
            assert len(set(route)) == len(route)
            assert all(problem.capabilities[k] in problem.demands[t] for t in route)
        legs = 0.0
        for k, route in enumerate(sol.routes):
            times = problem.times[problem.profiles[k]]
            prev = problem.n_targets + k
            for t in route:
                legs += times[prev, t]
                prev = t
        assert sol.objective == pytest.approx(legs)
        assert sol.lower_bound <= sol.objective + 1e-9
        served = sorted((t, problem.capabilities[k]) for k, r in enumerate(sol.routes) for t in r)
        wanted = sorted((t, c) for t, d in enumerate(problem.demands) for c in d)
        assert served == wanted


def test_check_routes_rejects_double_service():
    problem = random_problem(3, 2, seed=0)
    with pytest.raises(AssignmentError):
        check_routes(problem, [[0, 1, 2], [1]])
    with pytest.raises(AssignmentError):
        check_routes(problem, [[0, 0, 1, 2], []])
    with pytest.raises(AssignmentError):
        check_routes(problem, [[0, 1], []])


@pytest.mark.parametrize("algorithm", ["ga", "hgs"])
def test_same_seed_same_result(algorithm):
    # HGS under a time limit is not reproducible (iterations depend on machine load), so the
    # determinism test uses PyVRP's iteration-count stop.
    problem = random_problem(25, 4, n_caps=2, seed=11)
    opts = {"ga": {"generations": 60}, "hgs": {"max_iterations": 300}}[algorithm]
    a = solve(problem, algorithm, seed=3, options=opts)
    b = solve(problem, algorithm, seed=3, options=opts)
    assert a.routes == b.routes and a.objective == b.objective
    assert a.iterations == b.iterations


def test_ga_seed_matters_and_options_apply():
    problem = random_problem(25, 4, seed=11)
    a = solve(problem, "ga", seed=1, options={"generations": 5, "population": 10})
    b = solve(problem, "ga", seed=2, options={"generations": 5, "population": 10})
    assert a.iterations == 5
    assert a.routes != b.routes


def test_ga_improves_on_its_random_start():
    problem = random_problem(20, 3, seed=4)
    start = solve(problem, "ga", options={"generations": 0}).objective
    assert solve(problem, "ga", options={"generations": 150}).objective < start


def test_hgs_warm_start_is_never_worse_than_dtaa():
    problem = random_problem(40, 5, seed=9)
    dtaa = solve(problem, "dtaa").objective
    hgs = solve(problem, "hgs", options={"max_iterations": 50})
    assert hgs.objective <= dtaa + 1e-6
    assert hgs.iterations >= 50


def test_hgs_time_limit_is_respected():
    problem = random_problem(40, 5, n_caps=2, seed=9)
    sol = solve(problem, "hgs", options={"time_limit": 0.3, "warm_start": False})
    assert sol.runtime_s < 1.5


def test_exact_refuses_large_subproblems():
    problem = random_problem(14, 2, seed=0)
    with pytest.raises(AssignmentError) as err:
        solve(problem, "exact", options={"max_targets": 12})
    assert err.value.path == ("algorithm",)
    assert "12" in err.value.message
    with pytest.raises(AssignmentError) as err:
        solve(problem, "exact", options={"max_targets": 3000})
    assert err.value.path == ("options", "max_targets")
    # The makespan needs the Held-Karp search, which stops at 14 targets: refused by name.
    with pytest.raises(AssignmentError, match="objective makespan") as err:
        solve(replace(random_problem(16, 2, seed=0), objective="makespan"), "exact")
    assert err.value.path == ("algorithm",)


@pytest.mark.parametrize(
    ("algorithm", "options", "path"),
    [
        ("ga", {"generation": 3}, ("options", "generation")),
        ("dtaa", {"time_limit": 1}, ("options", "time_limit")),
        ("ga", {"mutation": 2.0}, ("options", "mutation")),
        ("ga", {"generations": "many"}, ("options", "generations")),
        ("hgs", {"warm_start": 1}, ("options", "warm_start")),
        ("hgs", {"time_limit": 0}, ("options", "time_limit")),
        ("lkh", None, ("algorithm",)),
    ],
)
def test_bad_options_and_algorithms_point_at_culprit(algorithm, options, path):
    with pytest.raises(AssignmentError) as err:
        solve(random_problem(4, 2, seed=0), algorithm, options=options)
    assert err.value.path == path


@pytest.mark.parametrize(
    ("algorithm", "options", "bound"),
    [
        ("ga", {"population": 10**9}, "20000"),
        ("ga", {"generations": 10**9}, "1000000"),
        ("ga", {"tournament": 10**9}, "100"),
        ("ga", {"population": 10, "tournament": 11}, "10"),
        ("hgs", {"time_limit": 1e9}, "3600"),
        ("hgs", {"time_limit": float("inf")}, "3600"),
        ("hgs", {"max_iterations": 10**9}, "10000000"),
        ("hgs", {"num_neighbours": 10**9}, "1000"),
        ("exact", {"max_targets": 10**9}, "1000"),
    ],
)
def test_huge_options_are_rejected_with_the_bound(algorithm, options, bound):
    with pytest.raises(AssignmentError) as err:
        solve(random_problem(4, 2, seed=0), algorithm, options=options)
    assert err.value.path == ("options", next(iter(options.keys() - {"population"}), "population"))
    assert bound in err.value.message


def test_options_at_the_bounds_are_accepted():
    sol = solve(
        random_problem(4, 2, seed=0),
        "ga",
        options={"population": 100, "tournament": 100, "generations": 2},
    )
    assert sol.iterations == 2


def test_numpy_scalars_are_accepted_as_options():
    sol = solve(random_problem(6, 2, seed=0), "ga", options={"generations": np.int64(3)})
    assert sol.iterations == 3


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_progress_ends_at_one_and_never_decreases(algorithm):
    seen: list[float] = []
    opts = {"hgs": {"time_limit": 0.3}, "ga": {"generations": 30}}.get(algorithm)
    solve(random_problem(8, 3, n_caps=2, seed=1), algorithm, options=opts, progress=seen.append)
    assert seen[-1] == 1.0
    assert all(0.0 <= f <= 1.0 for f in seen)
    assert seen == sorted(seen)


def test_routes_by_id_and_stats():
    problem = random_problem(6, 3, seed=2)
    sol = solve(problem, "dtaa")
    by_id = sol.routes_by_id(problem)
    assert list(by_id) == ["V1", "V2", "V3"]
    assert sorted(t for r in by_id.values() for t in r) == sorted(problem.target_ids)
    assert sol.rounds > 0 and sol.messages > 0 and sol.iterations is None
    assert solve(problem, "greedy").rounds is None


def test_greedy_moves_to_the_nearest_target_from_each_vehicle_end():
    # One vehicle at node 2: nearest is T1 (1 s), then from T1 nearest is T2 (2 s).
    times = np.array([[[0.0, 2.0, 9.0], [1.0, 0.0, 3.0], [9.0, 9.0, 0.0], [1.0, 4.0, 5.0]]])
    problem = Problem(
        times, ("T1", "T2", "T3"), ("V1",), (("A",),) * 3, ("A",), np.array([0]), np.zeros((1, 2))
    )
    sol = solve(problem, "greedy")
    assert sol.routes == ((0, 1, 2),)
    assert sol.objective == 1.0 + 2.0 + 3.0
