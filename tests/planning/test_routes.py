import numpy as np
import pytest
from driftfleet.workers.planning import (
    LinearField,
    PlanningSpec,
    Region,
    UniformField,
    build_graph,
    route,
    straight_route,
    target_fields,
    times_from,
)


def _setup(field, stencil=16, cell=10.0):
    spec = PlanningSpec(Region(0, 0, 400, 400), cell, stencil, field)
    return build_graph(spec, 1.0)


def test_straight_run_is_merged_into_one_segment():
    g = _setup(UniformField((0.0, 0.0)))
    start, end = np.array([55.0, 105.0]), np.array([355.0, 105.0])
    f = target_fields(g, end[None])
    r = route(g, f, 0, start)
    np.testing.assert_array_equal(r.points, [start, end])
    np.testing.assert_allclose(r.eta, [0.0, 300.0])
    np.testing.assert_allclose(r.heading[0], 0.0, atol=1e-12)
    assert np.isnan(r.heading[-1])


def test_heading_compensates_the_crosscurrent():
    # 0.5 m/s north: to make good due east steer 30 degrees south of east, at sqrt(0.75).
    g = _setup(UniformField((0.0, 0.5)))
    start, end = np.array([55.0, 105.0]), np.array([355.0, 105.0])
    r = route(g, target_fields(g, end[None]), 0, start)
    assert r.points.shape == (2, 2)
    np.testing.assert_allclose(r.heading[0], -np.pi / 6, atol=1e-12)
    np.testing.assert_allclose(r.travel_time, 300.0 / np.sqrt(0.75))


def test_route_reproduces_matrix_and_eq1_in_a_varying_field():
    field = LinearField(((1e-3, 5e-4), (-5e-4, 1e-3)))
    g = _setup(field, stencil=32)
    rng = np.random.default_rng(3)
    targets = rng.uniform(0, 400, (5, 2))
    starts = rng.uniform(0, 400, (4, 2))
    f = target_fields(g, targets)
    t = times_from(g, f, starts)
    for s, start in enumerate(starts):
        for k in range(len(targets)):
            r = route(g, f, k, start)
            assert r.travel_time == pytest.approx(t[s, k], rel=1e-12)
            assert r.eta[0] == 0.0 and r.eta[-1] == r.travel_time
            assert np.all(np.diff(r.eta) > 0)
            np.testing.assert_array_equal(r.points[0], start)
            np.testing.assert_array_equal(r.points[-1], targets[k])
            seg = np.diff(r.points, axis=0)
            # No two consecutive segments are collinear (runs merged).
            cross = seg[:-1, 0] * seg[1:, 1] - seg[:-1, 1] * seg[1:, 0]
            assert np.all(np.abs(cross) > 1e-9 * np.hypot(*seg[:-1].T) * np.hypot(*seg[1:].T))
            # Eq. (1) at each waypoint: v [cos psi, sin psi] + w points along the segment.
            assert np.all(np.isfinite(r.heading[:-1])) and np.isnan(r.heading[-1])
            water = np.column_stack([np.cos(r.heading[:-1]), np.sin(r.heading[:-1])])
            w = field.sample(r.points[:-1])  # current near the segment start
            ground = water + w
            cos = np.einsum("ij,ij->i", ground, seg) / (np.hypot(*ground.T) * np.hypot(*seg.T))
            assert np.all(cos > 0.999)


def test_zero_length_leg():
    g = _setup(UniformField((0.3, 0.0)))
    p = np.array([123.0, 321.0])
    r = route(g, target_fields(g, p[None]), 0, p)
    assert r.travel_time == 0.0 and r.points.shape == (2, 2)
    np.testing.assert_array_equal(r.eta, [0.0, 0.0])


def test_straight_route_for_given_matrices():
    r = straight_route(np.array([0.0, 0.0]), np.array([30.0, 40.0]), 25.0)
    np.testing.assert_array_equal(r.points, [[0, 0], [30, 40]])
    np.testing.assert_array_equal(r.eta, [0.0, 25.0])
    assert r.travel_time == 25.0 and np.all(np.isnan(r.heading))
