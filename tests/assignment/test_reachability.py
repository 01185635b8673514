"""Servability: a demand is feasible iff some vehicle of its capability reaches the target over
finite legs through the sub-problem's targets, each vehicle at its own speed profile."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from driftfleet.workers.assignment import ALGORITHMS, Problem, solve, split
from driftfleet.workers.assignment.split import SubProblem, servable, sub_costs
from driftfleet.workers.errors import UnreachableError

INF = np.inf
FAST = {"hgs": {"time_limit": 0.2}, "ga": {"generations": 30}}


def problem(times, demands, capabilities, profiles=None, target_ids=None):
    times = np.asarray(times, dtype=float)
    if times.ndim == 2:
        times = times[None]
    n, m = times.shape[2], len(capabilities)
    return Problem(
        times=times,
        target_ids=target_ids or tuple(f"T{i + 1}" for i in range(n)),
        vehicle_ids=tuple(f"V{k + 1}" for k in range(m)),
        demands=tuple(tuple(d) for d in demands),
        capabilities=tuple(capabilities),
        profiles=np.zeros(m, dtype=np.int64) if profiles is None else np.asarray(profiles),
        vehicle_positions=np.zeros((m, 2)),
    )


def chain():
    # V1 -> T1 = 3, V1 -> T2 = inf, T1 -> T2 = 5, T2 -> T1 = inf: only V1: [T1, T2] works.
    return problem([[0, 5], [INF, 0], [3, INF]], [["A"], ["A"]], ["A"])


def test_target_reached_only_through_another_target_is_accepted():
    subs = split(chain())
    assert servable(sub_costs(chain(), subs[0])).tolist() == [True, True]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_chain_is_solved_by_every_algorithm(algorithm):
    sol = solve(chain(), algorithm, seed=1, options=FAST.get(algorithm))
    assert sol.routes == ((0, 1),)
    assert sol.objective == 8.0


def test_targets_reaching_only_each_other_are_rejected():
    # T3 is fine; T1 and T2 reach each other but no vehicle reaches either.
    times = [[0, 1, 2], [1, 0, 2], [INF, INF, 0], [INF, INF, 4], [INF, INF, 6]]
    with pytest.raises(UnreachableError) as err:
        split(problem(times, [["A"], ["A"], ["A"]], ["A", "A"]))
    assert err.value.code == "unreachable"
    assert err.value.path == ("targets", 0, "demands", 0)
    assert err.value.message == "target 'T1' cannot be reached by any vehicle with capability 'A'"


def test_the_chain_must_stay_inside_the_capability():
    # T1 (demands B) would bridge V1 (A) to T2 (demands A), but V1 never visits T1.
    times = [[0, 5], [INF, 0], [3, INF], [1, INF]]
    with pytest.raises(UnreachableError) as err:
        split(problem(times, [["B"], ["A"]], ["A", "B"]))
    assert err.value.path == ("targets", 1, "demands", 0)
    assert "T2" in err.value.message and "'A'" in err.value.message


def test_each_vehicle_uses_its_own_profile():
    # V1 (profile 0) reaches T1, but T1 -> T2 is finite only in profile 1, whose vehicle V2
    # reaches neither target: T2 is unservable although the union of the graphs reaches it.
    times = np.array(
        [
            [[0, INF], [INF, 0], [3, INF], [INF, INF]],
            [[0, 5], [INF, 0], [INF, INF], [INF, INF]],
        ]
    )
    with pytest.raises(UnreachableError) as err:
        split(problem(times, [["A"], ["A"]], ["A", "A"], profiles=[0, 1]))
    assert err.value.path == ("targets", 1, "demands", 0)
    # With V2 able to reach T1, its profile carries it on to T2.
    times[1, 3, 0] = 7.0
    subs = split(problem(times, [["A"], ["A"]], ["A", "A"], profiles=[0, 1]))
    assert len(subs) == 1


def brute_servable(costs) -> np.ndarray:
    """Per-vehicle BFS over finite legs, the definition."""
    seen = np.zeros(costs.n, dtype=bool)
    for v in range(costs.m):
        between = costs.vehicle_between(v)
        queue = deque(np.flatnonzero(np.isfinite(costs.start[v])).tolist())
        mine = np.zeros(costs.n, dtype=bool)
        mine[list(queue)] = True
        while queue:
            i = queue.popleft()
            for j in np.flatnonzero(np.isfinite(between[i]) & ~mine):
                mine[j] = True
                queue.append(int(j))
        seen |= mine
    return seen


@pytest.mark.parametrize("seed", range(40))
def test_servable_matches_per_vehicle_search(seed):
    rng = np.random.default_rng(seed)
    n, m, n_prof = int(rng.integers(1, 9)), int(rng.integers(1, 5)), int(rng.integers(1, 4))
    times = rng.uniform(1, 10, size=(n_prof, n + m, n))
    times[rng.random(times.shape) < rng.uniform(0.5, 0.95)] = INF
    times[:, np.arange(n), np.arange(n)] = 0.0
    p = problem(times, [["A"]] * n, ["A"] * m, profiles=rng.integers(0, n_prof, m))
    costs = sub_costs(p, SubProblem("A", tuple(range(n)), tuple(range(m))))
    expected = brute_servable(costs)
    np.testing.assert_array_equal(servable(costs), expected)
    if expected.all():
        split(p)
    else:
        with pytest.raises(UnreachableError) as err:
            split(p)
        assert err.value.path == ("targets", int(np.argmin(expected)), "demands", 0)


def test_planner_matrix_with_a_boxed_in_target():
    from driftfleet.workers.planning import cost_matrix

    from tests.planning.helpers import boxed_in_spec

    spec, targets, vehicles = boxed_in_spec()  # V2 is boxed in with T2
    m = cost_matrix(spec, targets, vehicles, [1.0, 1.0])

    def make(demands):
        return Problem(
            m.times, ("T1", "T2"), ("V1", "V2"), demands, ("A", "B"), m.profiles, vehicles
        )

    assert len(split(make((("A",), ("B",))))) == 2
    with pytest.raises(UnreachableError) as err:
        split(make((("A",), ("A", "B"))))
    assert err.value.path == ("targets", 1, "demands", 0)
    assert "T2" in err.value.message and "'A'" in err.value.message
