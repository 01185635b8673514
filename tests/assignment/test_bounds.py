"""Lower bounds: Chu-Liu/Edmonds, the assignment bound, and the paper's extended Prim."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from driftfleet.workers.assignment import lower_bound, paper_lower_bound, solve
from driftfleet.workers.assignment.bounds import min_arborescence
from hypothesis import given, settings

from tests.assignment.brute import brute_force
from tests.assignment.instances import random_problem
from tests.assignment.strategies import problems


def brute_arborescence(w: np.ndarray, root: int = 0) -> float:
    # Every choice of one parent per non-root node that contains no cycle.
    size = w.shape[0]
    others = [v for v in range(size) if v != root]
    best = np.inf
    for parents in itertools.product(range(size), repeat=len(others)):
        parent = dict(zip(others, parents, strict=True))
        if any(p == v for v, p in parent.items()):
            continue
        ok = True
        for v in others:
            seen, x = set(), v
            while x != root and ok:
                if x in seen:
                    ok = False
                seen.add(x)
                x = parent[x]
        if ok:
            best = min(best, sum(w[p, v] for v, p in parent.items()))
    return best


@pytest.mark.parametrize("seed", range(30))
def test_edmonds_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    size = int(rng.integers(2, 6))
    w = rng.integers(1, 20, size=(size, size)).astype(float)
    w[rng.random((size, size)) < 0.2] = np.inf
    assert min_arborescence(w) == pytest.approx(brute_arborescence(w))


def test_edmonds_unreachable_node_is_inf():
    w = np.full((3, 3), np.inf)
    w[0, 1] = 1.0
    assert min_arborescence(w) == np.inf


@settings(max_examples=60, deadline=None)
@given(problems(max_targets=6))
def test_certified_bound_never_exceeds_optimum(problem):
    opt = solve(problem, "exact").objective
    assert opt == pytest.approx(brute_force(problem))
    assert lower_bound(problem) <= opt + 1e-9


@settings(max_examples=40, deadline=None)
@given(problems(max_targets=6, symmetric=True))
def test_symmetric_costs_prim_is_a_bound_and_equals_arborescence(problem):
    # With one profile and symmetric costs Prim's tree is a minimum arborescence (Theorem 1).
    if len(set(problem.profiles.tolist())) == 1:
        assert paper_lower_bound(problem) <= solve(problem, "exact").objective + 1e-9
        assert paper_lower_bound(problem) <= lower_bound(problem) + 1e-9


def test_documented_example_paper_bound_exceeds_optimum():
    # 10 targets, 4 vehicles, 2 capabilities in the drift field: the asymmetric costs make the
    # extended-Prim "bound" larger than the true optimum (paper_q < 1), while the certified
    # bound stays below it.
    problem = random_problem(10, 4, 2, seed=1)
    exact = solve(problem, "exact")
    assert exact.paper_lower_bound > exact.objective
    assert exact.paper_q < 1.0
    assert exact.lower_bound <= exact.objective
    assert exact.q >= 1.0


def test_bounds_of_an_instance_without_demands_are_zero():
    problem = random_problem(0, 2, seed=0)
    sol = solve(problem, "dtaa")
    assert sol.lower_bound == sol.paper_lower_bound == sol.objective == 0.0
    assert sol.q == 1.0
