"""DTAA: the simulated distributed auction (Algorithm 2) and ordering (eqs. 11-12)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from driftfleet.workers.assignment import Problem, solve, split
from driftfleet.workers.assignment.dtaa import (
    centralised_assignment,
    check_connected,
    communication_graph,
    connecting_range,
    distributed_auction,
    order_assignment,
)
from driftfleet.workers.assignment.ordering import order_targets
from driftfleet.workers.assignment.split import SubCosts, sub_costs
from driftfleet.workers.errors import AssignmentError
from hypothesis import given, settings

from tests.assignment.dtaa_reference import neighbour_min, reference_auction
from tests.assignment.instances import random_problem
from tests.assignment.strategies import problems


def centralised_routes(problem):
    routes = [[] for _ in range(problem.n_vehicles)]
    for sub in split(problem):
        costs = sub_costs(problem, sub)
        for v, r in enumerate(order_assignment(costs, centralised_assignment(costs))):
            routes[sub.vehicles[v]] = [sub.targets[t] for t in r]
    return tuple(tuple(r) for r in routes)


def with_positions(problem, positions, communication_range):
    return dataclasses.replace(
        problem, vehicle_positions=positions, communication_range=communication_range
    )


def line(m):
    return np.c_[np.arange(m) * 100.0, np.zeros(m)], 100.0


def star(m):
    angles = np.linspace(0, 2 * np.pi, m - 1, endpoint=False)
    leaves = 100.0 * np.c_[np.cos(angles), np.sin(angles)]
    return np.vstack([[0.0, 0.0], leaves]), 100.0  # leaves 2 sin(pi/(m-1)) 100 m > 100 m apart


@pytest.mark.parametrize("shape", ["line", "star", "geometric", "complete"])
@pytest.mark.parametrize("seed", range(4))
def test_dtaa_equals_centralised_on_connected_networks(shape, seed):
    problem = random_problem(30, 6, n_caps=3, seed=seed)
    if shape == "line":
        problem = with_positions(problem, *line(6))
    elif shape == "star":
        problem = with_positions(problem, *star(6))
    elif shape == "geometric":
        # Random geometric graph at exactly its connectivity threshold: as sparse as it gets.
        rng = np.random.default_rng(seed)
        pos = rng.uniform(0, 1000, size=(6, 2))
        problem = with_positions(problem, pos, connecting_range(pos))
    else:
        problem = with_positions(problem, problem.vehicle_positions, None)
    degree = check_connected(problem).sum(axis=1) - 1
    if shape == "star":
        assert sorted(degree.tolist()) == [1, 1, 1, 1, 1, 5]
    if shape == "line":
        assert sorted(degree.tolist()) == [1, 1, 2, 2, 2, 2]
    assert solve(problem, "dtaa").routes == centralised_routes(problem)


def test_line_needs_more_rounds_than_complete_graph():
    base = random_problem(20, 6, seed=2)
    complete = solve(with_positions(base, base.vehicle_positions, None), "dtaa")
    chain = solve(with_positions(base, *line(6)), "dtaa")
    assert chain.routes == complete.routes
    # Complete graph: one round spreads the minimum, a second one detects quiescence.
    assert complete.rounds == 2 * 20
    assert complete.messages == complete.rounds * 6 * 5
    assert chain.rounds > complete.rounds
    # Never more than |R| rounds per auctioned target (Theorem 2).
    assert chain.rounds <= 20 * 6
    assert chain.messages == chain.rounds * 2 * 5  # 5 undirected links on a line of 6


def test_vehicles_without_the_capability_relay_bids():
    # V1 and V3 share capability A but are only connected through V2, which has B.
    times = np.array([[[0.0, 9.0], [9.0, 0.0], [1.0, 8.0], [5.0, 5.0], [8.0, 1.0]]])
    problem = Problem(
        times,
        ("T1", "T2"),
        ("V1", "V2", "V3"),
        (("A",), ("A",)),
        ("A", "B", "A"),
        np.zeros(3, dtype=int),
        np.array([[0.0, 0], [100, 0], [200, 0]]),
        100.0,
    )
    sol = solve(problem, "dtaa")
    assert sol.routes_by_id(problem) == {"V1": ["T1"], "V2": [], "V3": ["T2"]}


def test_disconnected_network_lists_components_and_range():
    problem = random_problem(5, 4, seed=0)
    pos = np.array([[0.0, 0.0], [50.0, 0.0], [500.0, 0.0], [530.0, 0.0]])
    problem = with_positions(problem, pos, 100.0)
    with pytest.raises(AssignmentError) as err:
        solve(problem, "dtaa")
    assert err.value.path == ("communication_range",)
    assert "[V1, V2]" in err.value.message and "[V3, V4]" in err.value.message
    assert "450 m" in err.value.message
    # The range it names does connect the fleet.
    solve(with_positions(problem, pos, 450.0), "dtaa")


def test_centralised_algorithms_ignore_the_radio_network():
    problem = random_problem(5, 2, seed=0)
    problem = with_positions(problem, np.array([[0.0, 0.0], [900.0, 0.0]]), 10.0)
    solve(problem, "greedy")


def test_auction_matches_extended_prim_with_heterogeneous_speeds():
    problem = random_problem(25, 5, seed=7, speeds=(0.7, 1.0, 1.6))
    for sub in split(problem):
        costs = sub_costs(problem, sub)
        adj = check_connected(problem)
        result = distributed_auction(costs, np.asarray(sub.vehicles), adj)
        assert result.assigned == centralised_assignment(costs)


def test_ordering_is_cheapest_insertion():
    start = np.array([1.0, 10.0, 10.0])
    between = np.array([[0.0, 1.0, 5.0], [5.0, 0.0, 1.0], [1.0, 5.0, 0.0]])
    # T0 first (cheapest from start), then T1 after T0, then T2 at the end.
    assert order_targets(start, between, [2, 1, 0]) == [0, 1, 2]
    assert order_targets(start, between, []) == []


@settings(max_examples=60, deadline=None)
@given(problems(max_targets=6, symmetric=True))
def test_lemma1_theorem3_on_symmetric_costs(problem):
    # f_DTAA <= f_da = 2 f_a <= 2 f_o when the travel cost matrix is symmetric (and metric).
    if len(set(problem.profiles.tolist())) > 1:
        problem = dataclasses.replace(problem, profiles=np.zeros_like(problem.profiles))
    dtaa = solve(problem, "dtaa")
    opt = solve(problem, "exact").objective
    f_da = 2 * dtaa.paper_lower_bound
    assert dtaa.objective <= f_da + 1e-6
    assert f_da <= 2 * opt + 1e-6


@pytest.mark.parametrize("seed", range(20))
def test_sparse_neighbour_min_equals_the_dense_one(seed):
    rng = np.random.default_rng(seed)
    m, u = int(rng.integers(1, 12)), int(rng.integers(1, 6))
    adjacency = rng.random((m, m)) < rng.uniform(0.0, 0.6)  # self-loops not guaranteed
    adjacency[rng.integers(0, m, size=int(rng.integers(0, m + 1)))] = False  # lonely rows
    state = rng.integers(0, m, size=(m, u))
    dense = np.where(adjacency[:, :, None], state[None, :, :], m).min(axis=1)
    rows, nbr_idx = np.nonzero(adjacency)
    degree = np.bincount(rows, minlength=m)
    seg_start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    sparse = neighbour_min(state, nbr_idx, seg_start, degree == 0, m)
    np.testing.assert_array_equal(sparse, dense)


def random_network(problem, shape, rng):
    m = problem.n_vehicles
    if shape == "line":
        return with_positions(problem, *line(m))
    if shape == "geometric":
        pos = rng.uniform(0, 1000, size=(m, 2))
        return with_positions(problem, pos, connecting_range(pos))
    if shape == "dense":
        pos = problem.vehicle_positions
        return with_positions(problem, pos, 2 * connecting_range(pos))
    return with_positions(problem, problem.vehicle_positions, None)


CASES = [
    # (n, m, capabilities, speeds, drift): the largest is the n200 m50; a drift above
    # the slowest speed leaves some legs unreachable (+inf bids).
    (200, 50, 1, (1.0,), 1.0),
    (200, 50, 3, (0.7, 1.0, 1.6), 1.0),
    (120, 30, 2, (0.35, 1.0), 1.0),
    (60, 20, 4, (1.0, 1.5), 0.5),
    (40, 12, 1, (1.0,), 1.0),
    (25, 7, 3, (0.8, 1.2), 1.0),
]


@pytest.mark.parametrize("shape", ["geometric", "line", "dense", "complete"])
@pytest.mark.parametrize("case", range(len(CASES)))
def test_auction_equals_the_round_by_round_exchange(case, shape):
    n, m, caps, speeds, drift = CASES[case]
    rng = np.random.default_rng(100 * case + len(shape))
    problem = random_problem(n, m, n_caps=caps, seed=case, speeds=speeds, drift=drift)
    problem = random_network(problem, shape, rng)
    adjacency = check_connected(problem)
    for sub in split(problem):
        if not sub.targets:
            continue
        costs = sub_costs(problem, sub)
        members = np.asarray(sub.vehicles, dtype=np.int64)
        assert distributed_auction(costs, members, adjacency) == reference_auction(
            costs, members, adjacency
        )


@pytest.mark.parametrize("seed", range(6))
def test_auction_fails_like_the_round_by_round_exchange(seed):
    # Bids of +inf for some targets: both report the same unreachable remainder, and agree on
    # everything they assigned before it.
    rng = np.random.default_rng(seed)
    n, m = 12, 5
    start = rng.uniform(1, 10, size=(m, n))
    cut = rng.integers(0, n, size=3)
    start[:, cut] = np.inf
    between = rng.uniform(1, 10, size=(1, n, n))
    if seed % 2:
        between[:, :, cut] = np.inf  # nobody ever reaches them: the auction must fail
    costs = SubCosts(start=start, between=between, profile=np.zeros(m, dtype=np.int64))
    adjacency = communication_graph(rng.uniform(0, 300, size=(m, 2)), None)
    members = np.arange(m)
    try:
        expected = reference_auction(costs, members, adjacency)
    except AssignmentError as err:
        assert seed % 2
        with pytest.raises(AssignmentError) as got:
            distributed_auction(costs, members, adjacency)
        assert got.value.path == err.path == ("targets",)
    else:
        assert not seed % 2
        assert distributed_auction(costs, members, adjacency) == expected


def test_the_largest_auction_takes_well_under_a_second_of_work() -> None:
    # n500 m100 (the contract's maximum): the round-by-round exchange took 13.7 s; the
    # auction from best bids and hop eccentricities takes about 0.1 s. 5 s leaves room for
    # a loaded machine while still failing on the old O(edges x n)-per-round simulation.
    import time

    problem = random_problem(500, 100, seed=1, communication_range=None)
    started = time.perf_counter()
    sol = solve(problem, "dtaa")
    assert time.perf_counter() - started < 5.0
    assert sorted(t for r in sol.routes for t in r) == list(range(500))
    assert sol.messages == sol.rounds * 100 * 99  # complete graph: every ordered pair
