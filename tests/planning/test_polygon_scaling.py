"""Polygon containment at scale: identical to the dense method, with bounded memory."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest

from driftfleet.workers.planning import Polygon


def dense_contains(vertices: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The previous (points x edges) broadcast implementation, kept as the reference."""
    v = np.asarray(vertices, dtype=float)
    a = v[None, :, :]
    b = np.roll(v, -1, axis=0)[None, :, :]
    px = p[:, 0:1]
    py = p[:, 1:2]
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    straddles = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
        inside = np.count_nonzero(straddles & (px < x_cross), axis=1) % 2 == 1
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        scale = np.hypot(bx - ax, by - ay) + 1e-300
        on_line = np.abs(cross) / scale <= 1e-9 * (1.0 + np.abs(px) + np.abs(py))
    in_box = (
        (px >= np.minimum(ax, bx) - 1e-12)
        & (px <= np.maximum(ax, bx) + 1e-12)
        & (py >= np.minimum(ay, by) - 1e-12)
        & (py <= np.maximum(ay, by) + 1e-12)
    )
    return inside | np.any(on_line & in_box, axis=1)


def star(n_vertices: int, centre=(500.0, 500.0), r_in=150.0, r_out=400.0, seed=0):
    """A jagged star-shaped polygon (concave, many edges cross each row)."""
    rng = np.random.default_rng(seed)
    angle = np.sort(rng.uniform(0, 2 * np.pi, n_vertices))
    radius = np.where(np.arange(n_vertices) % 2 == 0, r_out, r_in) * rng.uniform(
        0.8, 1.0, n_vertices
    )
    return np.column_stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)])


def grid_points(side: int, extent=1000.0) -> np.ndarray:
    c = (np.arange(side) + 0.5) * (extent / side)
    xx, yy = np.meshgrid(c, c)
    return np.column_stack([xx.ravel(), yy.ravel()])


@pytest.mark.parametrize("seed", range(4))
def test_same_mask_as_the_dense_method(seed):
    rng = np.random.default_rng(seed)
    verts = star(int(rng.integers(3, 60)), seed=seed)
    if seed == 0:  # integer grid-aligned polygon, so grid points land exactly on edges
        verts = np.array([[0, 0], [40, 0], [40, 10], [10, 10], [10, 40], [0, 40]], float) * 20
    edge_pts = []
    for a, b in zip(verts, np.roll(verts, -1, axis=0), strict=True):
        t = rng.uniform(0, 1, 5)
        edge_pts.append(a + t[:, None] * (b - a))
    pts = np.vstack(
        [
            grid_points(60),
            rng.uniform(-100, 1100, size=(2000, 2)),
            verts,
            *edge_pts,
            verts + rng.normal(0, 1e-10, verts.shape),
            [[np.nan, 1.0], [np.inf, 500.0], [-np.inf, 500.0]],
        ]
    )
    poly = Polygon(tuple(map(tuple, verts)))
    expected = dense_contains(verts, pts)
    got = poly.contains(pts)
    np.testing.assert_array_equal(got, expected)
    assert expected.any() and not expected.all()


def test_empty_and_all_outside():
    poly = Polygon(((0, 0), (1, 0), (0, 1)))
    assert poly.contains(np.zeros((0, 2))).shape == (0,)
    assert not poly.contains(np.array([[5.0, 5.0], [-3.0, 0.5]])).any()


def test_many_points_many_vertices_bounded_memory():
    pts = grid_points(500)  # 250k points
    verts = star(1000, seed=3)
    poly = Polygon(tuple(map(tuple, verts)))
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        mask = poly.contains(pts)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    elapsed = time.perf_counter() - t0
    assert peak < 300e6, f"peak {peak / 1e6:.0f} MB"
    assert elapsed < 20.0
    # Spot-check against the dense method on a sample (the full dense run needs ~GBs).
    sample = np.random.default_rng(0).choice(pts.shape[0], 5000, replace=False)
    np.testing.assert_array_equal(mask[sample], dense_contains(verts, pts[sample]))
    assert 0.1 < mask.mean() < 0.5
