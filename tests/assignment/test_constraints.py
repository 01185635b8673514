"""Mission constraints in the pure package: service time, recovery points, endurance and
the makespan objective, against brute force on tiny instances."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from driftfleet.schemas.jobs import UNCONSTRAINED_ONLY as SCHEMA_UNCONSTRAINED_ONLY
from driftfleet.workers.assignment import (
    UNCONSTRAINED_ONLY,
    Problem,
    check_routes,
    lower_bound,
    makespan,
    route_duration,
    solve,
    total_time,
)
from driftfleet.workers.errors import AssignmentError, InfeasibleError

from tests.assignment.brute import brute_force_mission
from tests.assignment.golden import results
from tests.assignment.instances import random_problem

SERVICE = 120.0
HGS = {"max_iterations": 300}


def mission(seed: int, objective: str) -> tuple[Problem, float]:
    """6 targets, 2 vehicles, 120 s service, random recovery legs, and an endurance half way
    between the optimal makespan and the makespan of the total-time optimum (so it binds).
    Returns the problem and the unconstrained total-time optimum's makespan."""
    base = random_problem(6, 2, 1, seed=seed)
    rng = np.random.default_rng(seed)
    open_ = replace(base, service=np.full(6, SERVICE), end_times=rng.uniform(100, 600, (2, 6)))
    free = solve(open_, "exact")
    tightest = solve(replace(open_, objective="makespan"), "exact").makespan
    endurance = np.full(2, 0.5 * (tightest + free.makespan))
    return replace(open_, endurance=endurance, objective=objective), free.makespan


@pytest.mark.parametrize("objective", ["total_time", "makespan"])
@pytest.mark.parametrize("seed", [0, 2, 3, 4])
def test_exact_and_hgs_against_brute_force(seed: int, objective: str) -> None:
    problem, free_makespan = mission(seed, objective)
    assert free_makespan > problem.endurance.max()  # the endurance binds
    optimum = brute_force_mission(problem)
    exact = solve(problem, "exact")
    assert exact.objective == pytest.approx(optimum, rel=1e-12)
    hgs = solve(problem, "hgs", seed=1, options=HGS)
    check_routes(problem, hgs.routes)  # endurance included
    assert hgs.objective <= optimum * 1.02
    for s in (exact, hgs):
        assert s.lower_bound <= optimum * (1 + 1e-12)
        assert s.q == pytest.approx(s.objective / s.lower_bound)
        assert s.total_time == pytest.approx(total_time(problem, s.routes))
        assert s.makespan == pytest.approx(makespan(problem, s.routes))
        assert s.objective == (s.makespan if objective == "makespan" else s.total_time)


@pytest.mark.parametrize("objective", ["total_time", "makespan"])
@pytest.mark.parametrize("algorithm", ["dtaa", "greedy"])
def test_heuristics_honour_or_report_infeasible(algorithm: str, objective: str) -> None:
    served = 0
    for seed in (0, 2, 3, 4, 5):
        problem, _ = mission(seed, objective)
        optimum = brute_force_mission(problem)
        try:
            s = solve(problem, algorithm)
        except InfeasibleError as exc:
            assert exc.code == "infeasible" and algorithm in exc.message
            continue
        served += 1
        check_routes(problem, s.routes)
        assert s.objective >= optimum * (1 - 1e-12)
        assert s.lower_bound <= optimum * (1 + 1e-12)
    assert served  # the extension serves some binding instances


def test_makespan_exact_breaks_ties_by_total_time() -> None:
    problem, _ = mission(2, "makespan")
    s = solve(problem, "exact")
    # No assignment with the same makespan has a smaller total time.
    capped = replace(
        problem, objective="total_time", endurance=np.minimum(problem.endurance, s.makespan)
    )
    assert s.total_time == pytest.approx(brute_force_mission(capped), rel=1e-12)


def test_service_time_and_final_leg_are_counted() -> None:
    times = np.array([[[0.0, 5.0], [5.0, 0.0], [3.0, 9.0]]])  # 2 targets, 1 vehicle
    base = Problem(
        times, ("T1", "T2"), ("V1",), (("A",), ("A",)), ("A",), np.array([0]), np.zeros((1, 2))
    )
    p = replace(base, service=np.array([10.0, 20.0]), end_times=np.array([[1.0, 100.0]]))
    s = solve(p, "exact")
    # V1 -> T2 -> T1 -> end: 9 + 5 + 1 + 30 of service beats V1 -> T1 -> T2 -> end (3+5+100+30).
    assert s.routes == ((1, 0),)
    assert s.objective == 45.0 == route_duration(p, 0, [1, 0])
    assert solve(base, "exact").routes == ((0, 1),)
    for algorithm in ("dtaa", "greedy", "hgs"):
        assert solve(p, algorithm, options=HGS if algorithm == "hgs" else None).objective >= 45.0


def test_bounds_never_exceed_brute_force_on_random_missions() -> None:
    for seed in range(6):
        for objective in ("total_time", "makespan"):
            problem, _ = mission(seed, objective)
            try:
                optimum = brute_force_mission(problem)
            except InfeasibleError:
                continue
            assert lower_bound(problem) <= optimum * (1 + 1e-12)


def test_infeasible_endurance_names_targets_and_capability() -> None:
    problem, _ = mission(0, "total_time")
    tight = replace(problem, endurance=np.full(2, 200.0))
    for algorithm in ("dtaa", "greedy", "exact", "hgs"):
        with pytest.raises(InfeasibleError) as info:
            solve(tight, algorithm, options=HGS if algorithm == "hgs" else None)
        assert info.value.code == "infeasible"
        assert "capability 'C0'" in info.value.message and "'T" in info.value.message
        assert info.value.path[0] == "targets"


def test_exact_reports_combinations_no_endurance_can_meet() -> None:
    problem, _ = mission(3, "total_time")
    tightest = solve(replace(problem, objective="makespan", endurance=None), "exact").makespan
    # Every target fits alone, but not all of them within 90 % of the best makespan.
    squeezed = replace(problem, endurance=np.full(2, 0.9 * tightest))
    with pytest.raises(InfeasibleError, match="exact search"):
        solve(squeezed, "exact")


@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"endurance": np.array([1e6, np.inf])}, "endurance (vehicle V1)"),
        ({"service": np.array([0, 0, 5.0, 0, 0, 0])}, "service_time (target T3)"),
        ({"end_times": np.ones((2, 6))}, "end (vehicle V1)"),
        ({"objective": "makespan"}, "objective makespan"),
    ],
)
def test_ga_refuses_each_constraint(change: dict[str, object], named: str) -> None:
    problem = replace(random_problem(6, 2, 1, seed=0), **change)  # type: ignore[arg-type]
    with pytest.raises(AssignmentError) as info:
        solve(problem, "ga")
    assert info.value.path == ("algorithm",)
    assert info.value.message.startswith("ga does not support") and named in info.value.message


def test_refusing_algorithms_agree_with_the_schema() -> None:
    assert UNCONSTRAINED_ONLY == SCHEMA_UNCONSTRAINED_ONLY


def test_unconstrained_results_are_bit_for_bit_unchanged() -> None:
    # Written by the code before mission constraints existed (tests/assignment/golden.py).
    golden = json.loads((Path(__file__).parent / "data" / "unconstrained_golden.json").read_text())
    # Routes and objectives bit for bit; the certified bound may only have risen (issue 21:
    # the LP bound with cuts), and the exact solver's bound is its proven optimum.
    got = json.loads(json.dumps(results()))
    assert len(got) == len(golden)
    for new, old in zip(got, golden, strict=True):
        assert (new["case"], new["algorithm"], new["routes"]) == (
            old["case"],
            old["algorithm"],
            old["routes"],
        )
        value, bound, q, paper_bound, paper_q = new["figures"]
        assert [value, paper_bound, paper_q] == [old["figures"][i] for i in (0, 3, 4)]
        assert float(bound) >= float(old["figures"][1]) * (1 - 1e-9)
        assert float(bound) <= float(value) * (1 + 1e-12)
        assert float(q) == pytest.approx(float(value) / float(bound), rel=1e-12)
        if new["algorithm"] == "exact":
            assert bound == value


def test_explicit_defaults_are_unconstrained() -> None:
    base = random_problem(7, 3, 2, seed=5)
    same = replace(
        base,
        service=np.zeros(7),
        endurance=np.full(3, np.inf),
        end_times=np.zeros((3, 7)),
        objective="total_time",
    )
    assert not same.constrained
    for algorithm in ("dtaa", "greedy", "exact", "ga"):
        a, b = solve(base, algorithm, seed=2), solve(same, algorithm, seed=2)
        assert (a.routes, a.objective, a.lower_bound) == (b.routes, b.objective, b.lower_bound)


def test_certified_bound_proves_infeasibility_before_any_solver() -> None:
    problem, _ = mission(0, "total_time")
    alone = (problem.times[0, 6, :] + problem.service + problem.end_times[0]).max()  # V1
    # Every target fits V1 alone, V2 hardly moves: the two endurances sum to less than the
    # certified total-time bound.
    tight = replace(problem, endurance=np.array([1.01 * alone, 1.0]))
    assert lower_bound(replace(tight, endurance=None)) > 1.01 * alone + 1.0
    for algorithm in ("dtaa", "exact"):
        with pytest.raises(InfeasibleError, match="certified bound") as info:
            solve(tight, algorithm)
        assert info.value.proven


@pytest.mark.parametrize("seed", [2, 4, 5, 8])
def test_hgs_makespan_with_several_capabilities_matches_exact(seed: int) -> None:
    # Instances where, without the re-solve of the capability that does not set the
    # makespan, hgs's total time was 4-11 % above exact's (which breaks ties by it).
    base = random_problem(16, 4, 2, seed=seed, multi_demand=0.2)
    problem = replace(base, service=np.full(16, SERVICE), objective="makespan")
    exact = solve(problem, "exact")
    hgs = solve(problem, "hgs", seed=1, options=HGS)
    assert hgs.makespan <= exact.makespan * 1.02
    assert hgs.total_time <= exact.total_time * 1.02
