import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning import (
    PLANNERS,
    concat_fields,
    cost_matrix,
    origin_fields,
    target_fields,
    times_from,
    times_to,
)

from .helpers import boxed_in_spec, paper_spec

ROOT = Path(__file__).resolve().parents[2]
TARGETS = np.array([[100.0, 200.0], [800.0, 900.0], [510.0, 420.0], [650.0, 100.0]])
VEHICLES = np.array([[50.0, 50.0], [900.0, 500.0], [300.0, 700.0]])


@pytest.fixture(scope="module", params=PLANNERS)
def matrix(request):
    return cost_matrix(paper_spec(20.0, 16, request.param), TARGETS, VEHICLES, [1.0, 2.0, 1.0])


def test_shape_profiles_and_diagonal(matrix):
    assert matrix.speeds == (1.0, 2.0)
    assert matrix.profiles.tolist() == [0, 1, 0]
    assert matrix.times.shape == (2, 7, 4)
    assert len(matrix.graphs) == len(matrix.fields) == 2
    np.testing.assert_array_equal(matrix.times[:, range(4), range(4)], 0.0)
    assert np.all(np.isfinite(matrix.times[:, :4])) and np.all(
        matrix.times[:, :4][:, ~np.eye(4, dtype=bool)] > 0
    )
    rows = matrix.vehicle_rows()
    assert np.all(np.isfinite(rows)) and np.all(rows > 0)
    # Asymmetric in a current (Remark 1); faster vehicles are faster everywhere.
    assert not np.allclose(matrix.times[0, :4], matrix.times[0, :4].T)
    off = ~np.eye(4, dtype=bool)
    assert np.all(matrix.times[1, :4][off] < matrix.times[0, :4][off])
    if matrix.origins[0] is not None:
        # Any-angle: a vehicle's row is planned at its own speed only.
        assert np.isinf(matrix.times[0, 4 + 1]).all() and np.isinf(matrix.times[1, [4, 6]]).all()
    else:
        full = ~np.eye(7, 4, dtype=bool)
        assert np.all(matrix.times[1][full] < matrix.times[0][full])


def test_rows_are_times_from_each_node(matrix):
    g, f = matrix.graphs[0], matrix.fields[0]
    np.testing.assert_array_equal(matrix.times[0, :4], times_from(g, f, TARGETS))
    if matrix.origins[0] is None:
        np.testing.assert_array_equal(matrix.times[0, 4:], times_from(g, f, VEHICLES))
    else:  # any-angle: each vehicle's row from its own forward search
        mine = matrix.origin_vehicles(0)
        out = origin_fields(g, VEHICLES[mine])
        np.testing.assert_array_equal(matrix.times[0, 4 + mine], times_to(g, out, TARGETS))
        # Both directions plan the same legs to the planner's accuracy.
        np.testing.assert_allclose(
            matrix.times[0, 4 + mine], times_from(g, f, VEHICLES[mine]), rtol=0.005
        )


def test_chunked_fields_are_identical(matrix):
    g = matrix.graphs[0]
    parts = [target_fields(g, TARGETS[a:b]) for a, b in ((0, 1), (1, 3), (3, 4))]
    joined = concat_fields(parts)
    np.testing.assert_array_equal(joined.times, matrix.fields[0].times)
    np.testing.assert_array_equal(joined.next_hop, matrix.fields[0].next_hop)
    np.testing.assert_array_equal(joined.points, TARGETS)


def test_replan_with_moved_vehicles_reuses_the_fields(matrix):
    moved = VEHICLES + np.array([[30.0, 10.0], [-40.0, 0.0], [0.0, 25.0]])
    spec = paper_spec(20.0, 16, matrix.graphs[0].spec.planner)
    fresh = cost_matrix(spec, TARGETS, moved, [1.0, 2.0, 1.0])
    for p in range(2):
        g = matrix.graphs[p]
        np.testing.assert_array_equal(fresh.times[p, :4], matrix.times[p, :4])
        if matrix.origins[p] is None:
            reused = times_from(g, matrix.fields[p], moved)
            np.testing.assert_array_equal(reused, fresh.times[p, 4:])
        else:  # a forward search per moved vehicle, the targets' fields untouched
            mine = matrix.origin_vehicles(p)
            rows = times_to(g, origin_fields(g, moved[mine]), TARGETS)
            np.testing.assert_array_equal(rows, fresh.times[p, 4 + mine])


def test_progress_is_monotone_and_ends_at_one():
    seen = []
    cost_matrix(paper_spec(25.0, 8), TARGETS, VEHICLES, [1.0, 1.5, 2.0], progress=seen.append)
    assert seen[-1] == 1.0 and all(0 <= x <= 1 for x in seen)
    assert seen == sorted(seen) and len(seen) >= 4


def test_bad_inputs_name_the_culprit():
    spec = paper_spec(20.0, 8)
    with pytest.raises(PlanningError) as err:
        cost_matrix(spec, TARGETS, VEHICLES, [1.0, -1.0, 1.0], vehicle_ids=["a", "b", "c"])
    assert err.value.path == ("vehicles", 1, "speed") and "b" in err.value.message
    bad = TARGETS.copy()
    bad[2] = [410.0, 400.0]
    with pytest.raises(PlanningError) as err:
        cost_matrix(spec, bad, VEHICLES, [1.0] * 3, target_ids=["T1", "T2", "T3", "T4"])
    assert err.value.path == ("targets", 2, "position") and "T3" in err.value.message


def test_boxed_in_target_is_infinite_from_outside_only():
    # Servability of demands is decided by workers.assignment.split (see
    # tests/assignment/test_reachability.py); the matrix only has to say inf.
    spec, targets, vehicles = boxed_in_spec()  # V2 is boxed in with T2
    m = cost_matrix(spec, targets, vehicles, [1.0, 1.0])
    assert np.isinf(m.times[0, 2, 1]) and np.isfinite(m.times[0, 3, 1])
    assert np.isinf(m.times[0, 0, 1]) and np.isfinite(m.times[0, 2, 0])


def test_pure_package_imports_no_service_dependencies():
    code = (
        "import sys, driftfleet.workers.planning as p\n"
        "bad = {'pydantic', 'redis', 'rq', 'fastapi', 'httpx', 'driftfleet.schemas',\n"
        "       'driftfleet.service'}\n"
        "print(sorted(m for m in sys.modules if m in bad or m.split('.')[0] in bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "[]"


def test_vehicle_rows_use_each_vehicles_profile(matrix):
    rows = matrix.vehicle_rows()
    assert rows.shape == (3, 4)
    np.testing.assert_array_equal(rows[1], matrix.times[1, 5])
    np.testing.assert_array_equal(rows[[0, 2]], matrix.times[0, [4, 6]])


def test_specs_are_hashable_for_the_cache():
    a, b = paper_spec(20.0, 16), paper_spec(20.0, 16)
    assert a == b and hash(a) == hash(b)
    assert paper_spec(20.0, 8) != a
