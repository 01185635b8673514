"""Validation of Problem and the capability split (Section 4, Remark 2)."""

from __future__ import annotations

import numpy as np
import pytest
from driftfleet.workers.assignment import Problem, split
from driftfleet.workers.errors import AssignmentError, UnreachableError

from tests.assignment.instances import drift_times, max_current, random_problem


def tiny(**overrides):
    # Two targets, two vehicles with capabilities A and B; T2 demands both (Remark 2).
    times = np.array([[[0.0, 4.0], [4.0, 0.0], [1.0, 3.0], [2.0, 1.0]]])
    args = {
        "times": times,
        "target_ids": ("T1", "T2"),
        "vehicle_ids": ("V1", "V2"),
        "demands": (("A",), ("A", "B")),
        "capabilities": ("A", "B"),
        "profiles": np.array([0, 0]),
        "vehicle_positions": np.zeros((2, 2)),
    }
    args.update(overrides)
    return Problem(**args)


def test_split_puts_multi_demand_target_in_each_subproblem():
    subs = {s.capability: s for s in split(tiny())}
    assert subs["A"].targets == (0, 1) and subs["A"].vehicles == (0,)
    assert subs["B"].targets == (1,) and subs["B"].vehicles == (1,)


def test_missing_capability_names_target_and_capability():
    with pytest.raises(AssignmentError) as err:
        split(tiny(demands=(("A",), ("B", "Z"))))
    assert err.value.path == ("targets", 1, "demands", 1)
    assert "T2" in err.value.message and "'Z'" in err.value.message


def test_unreachable_target_is_named():
    times = tiny().times.copy()
    times[0, [0, 2], 1] = np.inf  # nothing with capability A reaches T2
    with pytest.raises(UnreachableError) as err:
        split(tiny(times=times))
    assert err.value.code == "unreachable"
    assert err.value.path == ("targets", 1, "demands", 0)
    assert "T2" in err.value.message and "'A'" in err.value.message


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        ({"times": np.zeros((1, 3, 2))}, ("cost_matrix", "times")),
        ({"times": -np.ones((1, 4, 2))}, ("cost_matrix", "times", 0, 0)),
        ({"times": np.ones((1, 4, 2))}, ("cost_matrix", "times", 0, 0)),
        ({"demands": (("A", "A"), ("B",))}, ("targets", 0, "demands", 1)),
        ({"target_ids": ("T1", "T1")}, ("targets", 1, "id")),
        ({"profiles": np.array([0, 3])}, ("vehicles", 1, "speed")),
        ({"vehicle_positions": np.array([[0.0, np.nan], [0, 0]])}, ("vehicles", 0, "position")),
        ({"communication_range": -1.0}, ("communication_range",)),
        ({"vehicle_ids": (), "capabilities": ()}, ("vehicles",)),
    ],
)
def test_invalid_problem_points_at_culprit(overrides, path):
    with pytest.raises(AssignmentError) as err:
        tiny(**overrides)
    assert err.value.path == path


def test_problem_is_immutable_and_copies_input():
    times = tiny().times.copy()
    p = tiny(times=times)
    times[0, 2, 0] = 99.0
    assert p.times[0, 2, 0] == 1.0
    with pytest.raises(ValueError):
        p.times[0, 2, 0] = 5.0


def test_two_dimensional_times_mean_one_profile():
    p = tiny(times=tiny().times[0])
    assert p.times.shape == (1, 4, 2)


def test_random_instances_are_asymmetric():
    p = random_problem(6, 2, seed=3)
    block = p.times[0, :6, :6]
    assert not np.allclose(block, block.T)


def test_drift_times_are_infinite_where_the_current_wins():
    pts = np.random.default_rng(0).uniform(0, 1000, size=(40, 2))
    strong = drift_times(pts, speed=0.8, drift=1.8)  # current up to 0.92 m/s > 0.8 m/s
    assert not (strong < 0).any() and not np.isnan(strong).any()
    assert np.isinf(strong).any() and np.isfinite(strong).any()
    weak = drift_times(pts, speed=0.8, drift=1.0)  # current up to 0.51 m/s
    off = ~np.eye(40, dtype=bool)
    assert np.isfinite(weak).all() and (weak[off] > 0).all()
    # Against the current a leg is slower than with it, never faster than v + |current|.
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    assert (weak[off] >= dist[off] / (0.8 + max_current(1.0)) * (1 - 1e-12)).all()
    # Problem accepts the strong instance (inf marks impossible legs, no negative times).
    random_problem(8, 3, seed=0, drift=1.8, speeds=(0.8,))
