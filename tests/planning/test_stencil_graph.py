import numpy as np
import pytest
from driftfleet.workers.planning import (
    LinearField,
    PlanningSpec,
    Rectangle,
    Region,
    UniformField,
    build_graph,
    offsets,
)
from driftfleet.workers.planning.stencil import swept_cells

from .helpers import ground_speed


@pytest.mark.parametrize("stencil", [8, 16, 32])
def test_stencil_directions_are_distinct_and_farey(stencil):
    moves = offsets(stencil)
    angles = np.arctan2(moves[:, 1], moves[:, 0])
    assert len(np.unique(np.round(angles, 12))) == stencil
    # Consecutive moves have determinant 1 (so lattice points are integer combinations).
    nxt = np.roll(moves, -1, axis=0)
    assert np.all(moves[:, 0] * nxt[:, 1] - moves[:, 1] * nxt[:, 0] == 1)


def test_fig1_stencil_is_the_papers_eight_neighbours():
    assert {tuple(m) for m in offsets(8).tolist()} == {
        (1, 0),
        (1, 1),
        (0, 1),
        (-1, 1),
        (-1, 0),
        (-1, -1),
        (0, -1),
        (1, -1),
    }


def test_diagonal_sweeps_both_side_cells_and_knight_move_its_path():
    moves = [tuple(m) for m in offsets(16).tolist()]
    sweep = {m: {tuple(c) for c in s.tolist()} for m, s in zip(moves, swept_cells(16), strict=True)}
    assert sweep[(1, 1)] == {(0, 0), (1, 0), (0, 1), (1, 1)}
    assert sweep[(2, 1)] == {(0, 0), (1, 0), (1, 1), (2, 1)}
    moves32 = [tuple(m) for m in offsets(32).tolist()]
    sweep32 = {
        m: {tuple(c) for c in s.tolist()} for m, s in zip(moves32, swept_cells(32), strict=True)
    }
    # (3, 1) passes exactly through the corner at (1.5, 0.5): all four cells there count.
    assert sweep32[(3, 1)] == {(0, 0), (1, 0), (2, 0), (1, 1), (2, 1), (3, 1)}


def _brute_force_edges(spec, speed):
    """Python-loop reference: every cell, every move, per-cell geometry and eq. (5)."""
    ny, nx = spec.shape
    l = spec.cell_size

    def centre(ix, iy):
        return np.array([spec.region.x_min + (ix + 0.5) * l, spec.region.y_min + (iy + 0.5) * l])

    def free(ix, iy):
        if not (0 <= ix < nx and 0 <= iy < ny):
            return False
        c = centre(ix, iy)
        return not any(o.contains(c[None])[0] for o in spec.obstacles)

    edges = {}
    for iy in range(ny):
        for ix in range(nx):
            if not free(ix, iy):
                continue
            for (dx, dy), sweep in zip(
                offsets(spec.stencil).tolist(), swept_cells(spec.stencil), strict=True
            ):
                if not all(free(ix + cx, iy + cy) for cx, cy in sweep.tolist()):
                    continue
                a, b = centre(ix, iy), centre(ix + dx, iy + dy)
                w = spec.field.sample(((a + b) / 2)[None])[0]
                d = b - a
                s = ground_speed(w, d / np.hypot(*d), speed)
                if s > 0:
                    edges[(ix, iy, ix + dx, iy + dy)] = np.hypot(*d) / s
    return edges


@pytest.mark.parametrize("stencil", [8, 16, 32])
def test_vectorised_graph_equals_brute_force(stencil):
    spec = PlanningSpec(
        Region(0, 0, 120, 90),
        10.0,
        stencil,
        LinearField(((0.01, 0.004), (-0.006, 0.008))),  # |w| up to ~1.4 > v: some edges drop
        (Rectangle((30, 60), (40, 50)), Rectangle((80, 90), (0, 30))),
    )
    g = build_graph(spec, 0.9)
    expected = _brute_force_edges(spec, 0.9)
    coo = g.csr.tocoo()
    got = {}
    for a, b, t in zip(coo.row, coo.col, coo.data, strict=True):
        got[(int(g.grid.ix[a]), int(g.grid.iy[a]), int(g.grid.ix[b]), int(g.grid.iy[b]))] = t
    assert got.keys() == expected.keys()
    np.testing.assert_allclose([got[k] for k in expected], list(expected.values()), rtol=1e-12)
    full = stencil * g.n_free
    assert coo.nnz < 0.95 * full  # obstacles, borders and the strong current removed edges


def test_no_corner_cutting_past_a_blocked_cell():
    # Only cell (1, 0) is blocked; the diagonal (0, 0) -> (1, 1) grazes its corner.
    spec = PlanningSpec(
        Region(0, 0, 30, 30), 10.0, 8, UniformField((0, 0)), (Rectangle((12, 18), (2, 8)),)
    )
    g = build_graph(spec, 1.0)
    a = g.grid.index[0, 0]
    b = g.grid.index[1, 1]
    assert np.isinf(g.edge_times([a], [b])[0])
    assert g.edge_times([a], [g.grid.index[1, 0]])[0] == pytest.approx(10.0)


def test_speed_profiles_scale_weights():
    spec = PlanningSpec(Region(0, 0, 50, 50), 10.0, 16, UniformField((0.0, 0.0)))
    slow, fast = build_graph(spec, 1.0), build_graph(spec, 2.0)
    np.testing.assert_allclose(slow.csr.data, 2 * fast.csr.data)
    assert slow.csr.data.min() == pytest.approx(10.0)


def test_strong_current_drops_upstream_and_cross_edges():
    spec = PlanningSpec(Region(0, 0, 50, 50), 10.0, 8, UniformField((2.0, 0.0)))
    g = build_graph(spec, 1.0)
    coo = g.csr.tocoo()
    dx = g.grid.ix[coo.col] - g.grid.ix[coo.row]
    dy = g.grid.iy[coo.col] - g.grid.iy[coo.row]
    # |sin| <= 1/2 allows only courses within 30 degrees of downstream: due east only.
    assert set(zip(dx.tolist(), dy.tolist(), strict=True)) == {(1, 0)}
    np.testing.assert_allclose(coo.data, 10.0 / 3.0)
