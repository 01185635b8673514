"""The default any-angle planner against continuous optima, executed routes and obstacles."""

import itertools

import numpy as np
import pytest
from driftfleet.workers.planning import (
    LinearField,
    PlanningSpec,
    Rectangle,
    Region,
    UniformField,
    build_graph,
    build_planner,
    cost_matrix,
    origin_fields,
    route,
    route_from,
    target_fields,
    time_to_go,
    times_from,
    times_to,
)
from shapely.geometry import LineString, box
from shapely.ops import unary_union

from benchmarks.zermelo import linear_time, uniform_time

from .helpers import PAPER_GRADIENT, PAPER_OBSTACLES, ground_speed

V = 1.0
TARGET = np.array([203.0, 198.0])


DIRECTIONS = pytest.mark.parametrize("direction", ["to", "from"])
"""Every accuracy test runs on the time-to-go search towards a target ("to", the matrix
columns) and on the forward search out of a vehicle's start ("from", its row)."""


def _times(g, sources, targets, direction):
    """``(s, k)`` leg times from ``sources`` to ``targets`` by a search of ``direction``."""
    if direction == "to":
        return times_from(g, target_fields(g, targets), sources)
    return times_to(g, origin_fields(g, sources), targets)


def _uniform_times(w, sources, cell=10.0, direction="to"):
    spec = PlanningSpec(Region(0, 0, 400, 400), cell, 16, UniformField(tuple(w)))
    g = build_planner(spec, V)
    return _times(g, sources, TARGET[None], direction)[:, 0]


def _ring(radius, angles):
    return TARGET[None] - radius * np.column_stack([np.cos(angles), np.sin(angles)])


@pytest.mark.parametrize("ratio", [0.0, 0.3, 0.54, 0.7, 0.8, 0.9])
@pytest.mark.parametrize("current_angle", [0.0, 0.4, 1.1, 2.6, 4.0])
@DIRECTIONS
def test_uniform_current_matches_the_closed_form_in_every_direction(
    ratio, current_angle, direction
):
    w = ratio * V * np.array([np.cos(current_angle), np.sin(current_angle)])
    courses = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    sources = _ring(170.0, courses)
    got = _uniform_times(w, sources, direction=direction)
    want = np.array([uniform_time(TARGET - s, w, V) for s in sources])
    excess = got / want - 1
    assert np.all(excess <= 0.01), excess.max()
    assert np.all(excess >= -0.002), excess.min()


@pytest.mark.parametrize("ratio", [1.3, 3.0])
@DIRECTIONS
def test_current_faster_than_the_vehicle_reaches_exactly_the_cone(ratio, direction):
    """With |w| > v the vehicle can hold a course within asin(v/|w|) of downstream only."""
    w = np.array([ratio * V, 0.0])
    half = np.arcsin(V / ratio)
    off = np.concatenate(
        [
            np.linspace(-half + 0.05, half - 0.05, 15),  # inside the cone
            np.array([half + 0.05, -half - 0.05, 1.5, np.pi]),
        ]
    )  # outside
    sources = _ring(150.0, off)
    got = _uniform_times(w, sources, direction=direction)
    inside = np.abs(off) < half
    want = np.array([uniform_time(TARGET - s, w, V) for s in sources[inside]])
    np.testing.assert_array_less(got[inside] / want - 1, 0.01)
    assert np.all(got[inside] / want - 1 >= -0.002)
    assert np.all(np.isinf(got[~inside]))


@DIRECTIONS
def test_8_degrees_off_a_3_ms_current_is_reachable(direction):
    """The issue's example: the stencil calls it unreachable, the vehicle can do it."""
    w = np.array([3.0, 0.0])
    src = _ring(200.0, np.array([np.radians(8.0)]))
    got = _uniform_times(w, src, direction=direction)[0]
    assert got == pytest.approx(uniform_time(TARGET - src[0], w, V), rel=0.01)


PAIRS = np.array(
    [
        [[80.0, 90.0], [910.0, 870.0]],
        [[900.0, 120.0], [130.0, 860.0]],
        [[500.0, 950.0], [520.0, 60.0]],
        [[70.0, 600.0], [940.0, 420.0]],
        [[610.0, 330.0], [260.0, 740.0]],
        [[950.0, 950.0], [60.0, 60.0]],
    ]
)


def _paper_times(pairs, cell, direction="to"):
    spec = PlanningSpec(Region(0, 0, 1000, 1000), cell, 16, LinearField(PAPER_GRADIENT))
    g = build_planner(spec, V)
    return np.diag(_times(g, pairs[:, 0], pairs[:, 1], direction))


@DIRECTIONS
def test_paper_field_is_within_half_a_percent_of_the_zermelo_extremal(direction):
    got = _paper_times(PAIRS, 10.0, direction)
    want = np.array([linear_time(PAPER_GRADIENT, s, t, V) for s, t in PAIRS])
    excess = got / want - 1
    assert np.all(excess <= 0.005), excess
    assert np.all(excess >= -0.002), excess


def test_the_shooting_oracle_agrees_with_a_fine_reference():
    """The oracle is never beaten by a feasible fine-grid route and is close to it."""
    pairs = PAIRS[:2]
    fine = _paper_times(pairs, 4.0)
    want = np.array([linear_time(PAPER_GRADIENT, s, t, V) for s, t in pairs])
    assert np.all(want <= fine * (1 + 1e-6))
    assert np.all(fine / want - 1 < 0.002)


def _executed(points, field, speed, samples=400):
    """Time to fly a polyline holding each segment's course by eq. (1) while the current
    varies along it: the integral of ds / ground speed, finely sampled (independent code)."""
    etas = [0.0]
    for a, b in itertools.pairwise(points):
        length = float(np.hypot(*(b - a)))
        u = (b - a) / length
        s = (np.arange(samples) + 0.5) / samples
        w = field.sample(a + s[:, None] * (b - a))
        g = np.array([ground_speed(wi, u, speed) for wi in w])
        assert np.all(g > 0)
        etas.append(etas[-1] + float(np.sum(length / samples / g)))
    return np.array(etas)


def _paper_matrix(planner="anyangle", cell=10.0):
    spec = PlanningSpec(
        Region(0, 0, 1000, 1000), cell, 16, LinearField(PAPER_GRADIENT), PAPER_OBSTACLES, planner
    )
    rng = np.random.default_rng(5)
    g = build_planner(spec, V)
    free = g.grid.centres[rng.choice(g.n_free, 10, replace=False)] + rng.uniform(-4, 4, (10, 2))
    return spec, free, cost_matrix(spec, free[:6], free[6:], [V] * 4)


def test_routes_execute_through_the_field_in_their_travel_time():
    spec, _pts, m = _paper_matrix()
    for i in range(10):
        for j in range(6):
            if i == j:
                continue
            # Rows of the targets on the targets' fields, of the vehicles on their own.
            r = m.leg(0, i, j)
            assert r.travel_time == m.times[0, i, j]
            executed = _executed(r.points, spec.field, V)
            np.testing.assert_allclose(r.eta, executed, rtol=0.003)
            # Eq. (1) at each waypoint, with the current where the segment starts.
            seg = np.diff(r.points, axis=0)
            water = np.column_stack([np.cos(r.heading[:-1]), np.sin(r.heading[:-1])])
            ground = V * water + spec.field.sample(r.points[:-1])
            cross = ground[:, 0] * seg[:, 1] - ground[:, 1] * seg[:, 0]
            np.testing.assert_allclose(cross / np.hypot(*seg.T), 0.0, atol=1e-9)
            assert np.all(np.einsum("ij,ij->i", ground, seg) > 0)


def _blocked_union(grid):
    iy, ix = np.nonzero(grid.blocked)
    ox, oy = grid.origin
    c = grid.cell
    return unary_union(
        [
            box(ox + x * c, oy + y * c, ox + (x + 1) * c, oy + (y + 1) * c)
            for x, y in zip(ix, iy, strict=True)
        ]
    )


def test_no_route_touches_a_blocked_cell_not_even_at_a_corner():
    # Two blocked cells touching at one corner, with the straight line through that corner.
    corner = (Rectangle((100, 110), (100, 110)), Rectangle((110, 120), (110, 120)))
    spec = PlanningSpec(
        Region(0, 0, 300, 300),
        10.0,
        16,
        UniformField((0.2, 0.1)),
        (*corner, Rectangle((150, 160), (20, 200))),
    )
    g = build_planner(spec, V)
    blocked = _blocked_union(g.grid)
    starts = np.array([[115.0, 95.0], [5.0, 5.0], [100.0, 150.0], [290.0, 20.0]])
    ends = np.array([[105.0, 115.0], [125.0, 125.0], [270.0, 150.0], [20.0, 290.0]])
    f = target_fields(g, ends)
    out = origin_fields(g, starts)
    for i, s in enumerate(starts):
        for j in range(len(ends)):
            r = route(g, f, j, s)
            assert not LineString(r.points).intersects(blocked)
            r = route_from(g, out, i, ends[j])  # the forward search's leg alike
            assert not LineString(r.points).intersects(blocked)
            np.testing.assert_array_equal(r.points[[0, -1]], [s, ends[j]])
    _, _, m = _paper_matrix()
    g, f = m.graphs[0], m.fields[0]
    blocked = _blocked_union(g.grid)
    for j in range(6):
        for s in f.points:
            assert not LineString(route(g, f, j, s).points).intersects(blocked)
        for i in range(6, 10):
            assert not LineString(m.leg(0, i, j).points).intersects(blocked)


@pytest.mark.parametrize("w", [(0.0, 0.0), (0.3, 0.0), (0.0, -0.4)])
def test_obstacle_detour_matches_the_corner_path(w):
    """Around a wall in a uniform current the optimum runs straight via the blocked
    region's corners (the fine reference: exact geometry, no grid)."""
    spec = PlanningSpec(
        Region(0, 0, 1000, 1000), 10.0, 16, UniformField(w), (Rectangle((495, 505), (0, 700)),)
    )
    g = build_planner(spec, V)
    s, t = np.array([300.0, 300.0]), np.array([700.0, 310.0])
    got = times_from(g, target_fields(g, t[None]), s[None])[0, 0]
    wv = np.asarray(w)
    corners = [np.array([490.0, 700.0]), np.array([510.0, 700.0])]  # blocked: [490,510]x[0,700]
    legs = [s, *corners, t]
    want = sum(uniform_time(b - a, wv, V) for a, b in itertools.pairwise(legs))
    assert want <= got * (1 + 1e-9)
    assert got / want - 1 < 0.01


def test_stencil_planner_is_the_stencil_graph_bit_for_bit():
    spec, pts, m = _paper_matrix("stencil", 20.0)
    g = build_graph(spec, V)
    f = time_to_go.target_fields(g, pts[:6])
    np.testing.assert_array_equal(m.fields[0].times, f.times)
    np.testing.assert_array_equal(m.fields[0].next_hop, f.next_hop)
    want = time_to_go.times_from(g, f, pts)
    want[np.arange(6), np.arange(6)] = 0.0
    np.testing.assert_array_equal(m.times[0], want)


def test_default_planner_chunks_are_bit_identical():
    _, pts, m = _paper_matrix()
    g = m.graphs[0]
    parts = [target_fields(g, pts[k : k + 1]) for k in range(6)]
    np.testing.assert_array_equal(np.vstack([p.times for p in parts]), m.fields[0].times)
    np.testing.assert_array_equal(np.vstack([p.next_hop for p in parts]), m.fields[0].next_hop)


def test_a_grid_field_sampling_a_linear_field_gives_the_linear_times():
    """Bilinear interpolation of a linear field is that field: the compiled grid sampling
    must reproduce the linear planner's numbers (and its routes must still execute)."""
    from driftfleet.workers.planning import GridField

    xs = np.arange(0.0, 1000.1, 50.0)
    gx, gy = np.meshgrid(xs, xs)
    (a, b), (c, d) = PAPER_GRADIENT
    grid_field = GridField((0.0, 0.0), 50.0, a * gx + b * gy, c * gx + d * gy)
    times = {}
    for name, field in (("grid", grid_field), ("linear", LinearField(PAPER_GRADIENT))):
        spec = PlanningSpec(Region(0, 0, 1000, 1000), 10.0, 16, field, PAPER_OBSTACLES)
        g = build_planner(spec, V)
        f = target_fields(g, PAIRS[:, 1])
        times[name] = times_from(g, f, PAIRS[:, 0])
        if name == "grid":
            r = route(g, f, 0, PAIRS[0, 0])
            np.testing.assert_allclose(r.eta, _executed(r.points, field, V), rtol=0.003)
    np.testing.assert_allclose(times["grid"], times["linear"], rtol=1e-9)
