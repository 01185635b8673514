"""Obstacles, strong currents and the paper's Fig. 2 setting, end to end."""

import itertools

import numpy as np
import pytest
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning import (
    GridField,
    LinearField,
    PlanningSpec,
    Rectangle,
    Region,
    UniformField,
    build_graph,
    move_times,
    route,
    target_fields,
    times_from,
)


def _leg(spec, start, end, speed=1.0):
    g = build_graph(spec, speed)
    f = target_fields(g, np.asarray([end], dtype=float))
    t = times_from(g, f, np.asarray([start], dtype=float))[0, 0]
    return g, f, t


def _samples(points, step=0.05):
    """Dense points along a polyline (independent of the planner's own segment test)."""
    out = []
    for a, b in itertools.pairwise(points):
        n = max(2, int(np.ceil(np.hypot(*(b - a)) / step)) + 1)
        out.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return np.vstack(out)


def _assert_clear(graph, points):
    pts = _samples(points)
    ix, iy = graph.grid.cell_of(pts)
    assert not graph.grid.blocked[iy, ix].any()


def _polyline_time(points, field, speed, step=0.1):
    """Time along a polyline, integrated in short pieces at each piece's own current."""
    pts = _samples(points, step)
    return float(move_times(pts[:-1], pts[1:], field, speed).sum())


WALL = Rectangle((480, 520), (100, 900))


def test_obstacle_forces_a_detour():
    free = PlanningSpec(Region(0, 0, 1000, 1000), 10.0, 16, UniformField((0, 0)))
    walled = PlanningSpec(free.region, 10.0, 16, free.field, (WALL,))
    start, end = (205.0, 505.0), (805.0, 505.0)
    _, _, t_free = _leg(free, start, end)
    g, f, t_wall = _leg(walled, start, end)
    np.testing.assert_allclose(t_free, 600.0)
    # Around the end of the wall: at least via (500, 900) or (500, 100), two straight lines.
    assert t_wall >= 2 * np.hypot(300, 395) - 1e-6
    r = route(g, f, 0, np.array(start))
    _assert_clear(g, r.points)
    assert r.points[:, 1].max() >= 900 or r.points[:, 1].min() <= 100


def test_walled_in_target_is_unreachable():
    box = (
        Rectangle((460, 550), (460, 470)),
        Rectangle((460, 550), (540, 550)),
        Rectangle((460, 470), (460, 550)),
        Rectangle((540, 550), (460, 550)),
    )
    spec = PlanningSpec(Region(0, 0, 1000, 1000), 10.0, 32, UniformField((0.1, 0.05)), box)
    g = build_graph(spec, 1.0)
    f = target_fields(g, np.array([[505.0, 505.0], [100.0, 100.0]]))
    t = times_from(g, f, np.array([[100.0, 900.0], [495.0, 515.0]]))
    assert np.isinf(t[0, 0]) and np.isfinite(t[0, 1])  # outside cannot get in
    assert np.isfinite(t[1, 0]) and np.isinf(t[1, 1])  # inside cannot get out
    with pytest.raises(PlanningError) as err:
        route(g, f, 0, np.array([100.0, 900.0]))
    assert err.value.path == ("targets", 0)


def test_strong_current_band_is_one_way():
    # A 2 m/s river flowing east across x in [400, 600]; the vehicle makes 1 m/s.
    xs = np.arange(0, 1001, 50.0)
    u_row = np.where((xs >= 400) & (xs <= 600), 2.0, 0.0)
    u = np.tile(u_row, (5, 1))
    spec = PlanningSpec(
        Region(0, 0, 1000, 200), 10.0, 16, GridField((0, 0), 50.0, u, np.zeros_like(u))
    )
    g = build_graph(spec, 1.0)
    west, east = np.array([[105.0, 105.0]]), np.array([[905.0, 105.0]])
    down = times_from(g, target_fields(g, east), west)[0, 0]
    up = times_from(g, target_fields(g, west), east)[0, 0]
    assert np.isfinite(down) and np.isinf(up)
    assert down < 800.0  # the river helps


def test_join_survives_an_infeasible_move_to_the_own_centre():
    # The current is 2 m/s east: a vehicle in the east half of a cell cannot go back to the
    # centre, so it must join at a downstream neighbour instead.
    spec = PlanningSpec(Region(0, 0, 200, 100), 10.0, 8, UniformField((2.0, 0.0)))
    g = build_graph(spec, 1.0)
    f = target_fields(g, np.array([[155.0, 55.0]]))
    start = np.array([58.0, 55.0])
    t = times_from(g, f, start[None])[0, 0]
    np.testing.assert_allclose(t, 97.0 / 3.0)
    r = route(g, f, 0, start)
    np.testing.assert_allclose(r.travel_time, t)
    assert r.points.shape == (2, 2)  # merged into one straight eastward segment


def test_grid_field_that_does_not_cover_the_region_is_an_error():
    u = np.zeros((3, 3))
    spec = PlanningSpec(Region(0, 0, 100, 100), 10.0, 8, GridField((0, 0), 25.0, u, u))
    with pytest.raises(PlanningError) as err:
        build_graph(spec, 1.0)
    assert err.value.path == ("field",)


def test_paper_fig2_path_bends_with_the_current_and_avoids_the_obstacle():
    # Fig. 2: v = 1, v_c = 1e-2 [0.3 x + 0.2 y, -0.2 x + 0.3 y], one obstacle. Going north
    # past a bar symmetric about x = 30: in calm water both sides tie, but here the current's
    # northward component is 0.05 m/s at x = 20 and 0.01 m/s at x = 40, so the west side wins.
    drift = LinearField(((3e-3, 2e-3), (-2e-3, 3e-3)))
    obstacle = Rectangle((20, 40), (25, 35))
    region = Region(0, 0, 60, 60)
    start, end = np.array([30.0, 5.0]), np.array([30.0, 55.0])
    spec = PlanningSpec(region, 1.0, 8, drift, (obstacle,))
    g, f, t = _leg(spec, start, end)
    r = route(g, f, 0, start)
    np.testing.assert_array_equal(r.points[0], start)
    np.testing.assert_array_equal(r.points[-1], end)
    assert r.travel_time == pytest.approx(t, rel=1e-12)
    # Avoids the obstacle: no sample of the polyline is strictly inside it.
    pts = _samples(r.points)
    inside = (pts[:, 0] > 20) & (pts[:, 0] < 40) & (pts[:, 1] > 25) & (pts[:, 1] < 35)
    assert not inside.any()
    _assert_clear(g, r.points)
    # The planned time is the polyline's time in the field (fine integration agrees).
    assert _polyline_time(r.points, drift, 1.0) == pytest.approx(t, rel=5e-3)
    # Bends with the current: west of the bar, and the mirror-image path is slower.
    assert r.points[:, 0].min() < 20 and r.points[:, 0].max() <= 31
    mirror = r.points * np.array([-1.0, 1.0]) + np.array([60.0, 0.0])
    assert _polyline_time(mirror, drift, 1.0) > t + 2.0
    # And the current helps overall: faster than the calm-water optimum (about 58.6 s).
    calm = PlanningSpec(region, 1.0, 8, UniformField((0, 0)), (obstacle,))
    assert t < _leg(calm, start, end)[2] - 1.0
