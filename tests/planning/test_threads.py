"""One job on several threads: the same bits as on one."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from driftfleet.workers import planning
from driftfleet.workers.planning import parallel

from tests.planning.helpers import paper_spec


def _job(planner: str) -> tuple:
    spec = paper_spec(25.0, 16, planner)
    grid = planning.rasterise(spec)
    rng = np.random.default_rng(11)
    points = rng.uniform(20, 980, (60, 2))
    points = points[grid.vertex_of(points) >= 0][:17]
    return spec, points[:12], points[12:], [1.0, 1.5, 1.0, 1.5, 2.0]


@pytest.mark.parametrize("planner", ["anyangle", "stencil"])
def test_cost_matrix_and_routes_are_bit_for_bit_on_1_and_2_threads(planner: str) -> None:
    args = _job(planner)
    one = planning.cost_matrix(*args, threads=1)
    two = planning.cost_matrix(*args, threads=2)
    assert np.isfinite(one.vehicle_rows()).all()
    assert np.array_equal(one.times, two.times)
    for a, b in zip(one.fields, two.fields, strict=True):
        assert np.array_equal(a.times, b.times) and np.array_equal(a.next_hop, b.next_hop)
    n = one.times.shape[2]
    for p in range(len(one.speeds)):
        for i in (0, 5, n + int(one.origin_vehicles(p)[0])):
            ra, rb = one.leg(p, i, 3), two.leg(p, i, 3)
            assert np.array_equal(ra.points, rb.points) and ra.travel_time == rb.travel_time


def test_the_setting_reaches_functions_called_without_a_count() -> None:
    spec, targets, _, _ = _job("anyangle")
    graph = planning.build_planner(spec, 1.0)
    seen: set[str] = set()
    original = parallel._executor

    def spy(size: int):
        seen.add(threading.current_thread().name)
        return original(size)

    parallel._executor = spy  # type: ignore[assignment]
    try:
        with planning.using_threads(2):
            assert planning.get_threads() == 2
            two = planning.target_fields(graph, targets)
        assert planning.get_threads() == 1  # the block's count does not outlive it
        one = planning.target_fields(graph, targets)
    finally:
        parallel._executor = original  # type: ignore[assignment]
    assert seen, "two threads were asked for but no pool was used"
    assert np.array_equal(one.times, two.times) and np.array_equal(one.next_hop, two.next_hop)


def test_pieces_cover_the_range_once_and_errors_surface() -> None:
    hits = np.zeros(103, dtype=int)
    lock = threading.Lock()

    def count(lo: int, hi: int) -> None:
        with lock:
            hits[lo:hi] += 1

    parallel.run_pieces(103, count, threads=3)
    assert (hits == 1).all()

    def fail(lo: int, hi: int) -> None:
        if lo <= 50 < hi:
            raise ValueError("piece 50")

    with pytest.raises(ValueError, match="piece 50"):
        parallel.run_pieces(103, fail, threads=2)


def test_driftfleet_threads_is_read_at_the_edges_with_per_entry_point_defaults(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from driftfleet.workers.runtime.settings import ThreadSettings, WorkerSettings
    from pydantic import ValidationError

    monkeypatch.delenv("DRIFTFLEET_THREADS", raising=False)
    assert ThreadSettings().threads_or(planning.machine_threads()) == planning.machine_threads()
    assert WorkerSettings().threads_or(1) == 1  # an RQ worker's default
    monkeypatch.setenv("DRIFTFLEET_THREADS", "3")
    assert ThreadSettings().threads_or(1) == 3 and WorkerSettings().threads == 3
    monkeypatch.setenv("DRIFTFLEET_THREADS", "0")
    with pytest.raises(ValidationError, match="threads"):
        ThreadSettings()
