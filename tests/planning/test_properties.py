"""Hypothesis properties of the matrix and routes (Remark 1 and the contract)."""

import os

import numpy as np
from driftfleet.workers.planning import (
    PLANNERS,
    LinearField,
    PlanningSpec,
    Rectangle,
    Region,
    UniformField,
    cost_matrix,
    times_from,
)
from driftfleet.workers.planning.grid import rasterise
from driftfleet.workers.planning.obstacles import inside_any
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SIZE = 200.0
V = 1.0
W_MAX = 0.6  # weak enough that every course is feasible, so snapping is bounded


@st.composite
def scenarios(draw):
    cell = draw(st.sampled_from([8.0, 10.0, 12.5]))
    stencil = draw(st.sampled_from([8, 16, 32]))
    planner = draw(st.sampled_from(PLANNERS))
    if draw(st.booleans()):
        ang = draw(st.floats(0, 2 * np.pi))
        mag = draw(st.floats(0, W_MAX))
        field = UniformField((mag * np.cos(ang), mag * np.sin(ang)))
    else:
        # |gradient @ xy| <= 2 * g * 200 * sqrt(2) with |g| <= 1e-3: at most 0.57 m/s.
        g = draw(st.lists(st.floats(-1e-3, 1e-3), min_size=4, max_size=4))
        field = LinearField(((g[0], g[1]), (g[2], g[3])))
    rects = []
    for _ in range(draw(st.integers(0, 3))):
        x0, y0 = draw(st.floats(0, 180)), draw(st.floats(0, 180))
        rects.append(
            Rectangle((x0, x0 + draw(st.floats(5, 60))), (y0, y0 + draw(st.floats(5, 60))))
        )
    spec = PlanningSpec(Region(0, 0, SIZE, SIZE), cell, stencil, field, tuple(rects), planner)
    grid = rasterise(spec)
    raw = draw(st.lists(st.tuples(st.floats(0, SIZE), st.floats(0, SIZE)), min_size=3, max_size=7))
    pts = np.array(raw)
    ok = ~inside_any(spec.obstacles, pts) & (grid.vertex_of(pts) >= 0)
    pts = pts[ok]
    if len(pts) < 3:
        pts = (
            grid.centres[draw(st.permutations(range(grid.n_free)))[:3]]
            if grid.n_free >= 3
            else None
        )
    return spec, pts


PROPS = settings(
    max_examples=int(os.environ.get("PLANNING_EXAMPLES", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)


def _matrix(spec, pts):
    n = len(pts) - 1
    return cost_matrix(spec, pts[:n], pts[n:], [V]), n


@PROPS
@given(scenarios())
def test_zero_diagonal_and_triangle_inequality_up_to_snapping(case):
    spec, pts = case
    if pts is None:
        return
    # All nodes as targets too, so t(i, j) exists for every ordered pair.
    m = cost_matrix(spec, pts, pts[:1], [V])
    t = m.times[0, : len(pts)]
    # The zero diagonal comes from the joins themselves, not only from cost_matrix's cleanup.
    np.testing.assert_array_equal(np.diag(times_from(m.graphs[0], m.fields[0], pts)), 0.0)
    np.testing.assert_array_equal(np.diag(t), 0.0)
    # Via j, a leg ends with a join onto j and the next starts with one off it; going past j
    # on the graph instead only differs by the stencil error on those short joins, well under
    # one cell at the slowest ground speed (measured worst: 0.07 of that).
    slack = spec.cell_size / (V - W_MAX)
    via = t[:, :, None] + t[None, :, :]  # t(i, j) + t(j, k)
    direct = np.broadcast_to(t[:, None, :], via.shape)  # t(i, k)
    finite = np.isfinite(via)
    if os.environ.get("PLANNING_REPORT"):
        worst = np.max(np.where(np.isfinite(via), t[:, None, :] - via, -np.inf))
        print("TRI", worst / (spec.cell_size / (V - W_MAX)), spec.stencil, len(spec.obstacles))
    # Reachability is transitive too: an inf direct entry fails this comparison.
    assert np.all(direct[finite] <= via[finite] + slack)


@PROPS
@given(scenarios())
def test_route_end_eta_equals_the_matrix_entry(case):
    spec, pts = case
    if pts is None:
        return
    m, n = _matrix(spec, pts)
    g = m.graphs[0]
    for i in range(n + 1):
        for j in range(n):
            t = m.times[0, i, j]
            if not np.isfinite(t):
                continue
            r = m.leg(0, i, j)
            assert abs(r.eta[-1] - t) <= 1e-9 * max(t, 1.0)
            assert r.travel_time == r.eta[-1] and r.eta[0] == 0.0
            assert np.all(np.diff(r.eta) >= 0)
            np.testing.assert_array_equal(r.points[[0, -1]], [pts[i], pts[j]])
            # The polyline never enters a blocked cell (dense samples, independent check).
            seg = np.diff(r.points, axis=0)
            for a, d in zip(r.points[:-1], seg, strict=True):
                s = a + np.linspace(0, 1, 64)[:, None] * d
                ix, iy = g.grid.cell_of(s)
                assert not g.grid.blocked[iy, ix].any()
