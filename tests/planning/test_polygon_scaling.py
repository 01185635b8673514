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


def _random_polygon(rng: np.random.Generator, kind: int) -> np.ndarray:
    """Polygons that exercise every branch of the raster fill: jagged stars, integer
    vertices on cell boundaries, random self-crossing outlines, near-horizontal edges and
    vertices (and edges) exactly on cell centres."""
    n = int(rng.integers(3, 40))
    if kind == 0:
        return star(n, seed=int(rng.integers(1 << 30)))
    if kind == 1:
        return rng.integers(0, 20, size=(n, 2)).astype(float) * 5
    if kind == 2:
        return rng.uniform(-50, 1050, size=(n, 2))
    if kind == 3:
        v = rng.uniform(0, 1000, size=(n, 2))
        v[1::2, 1] = v[0::2, 1][: v[1::2].shape[0]] + rng.normal(0, 1e-10, v[1::2].shape[0])
        return v
    return (rng.integers(0, 100, size=(n, 2)) + 0.5) * 10.0


@pytest.mark.parametrize("cell", [10.0, 7.3, 25.0])
def test_raster_fill_same_as_point_containment(cell):
    """`cells_inside` (scanline) equals `contains` on every cell centre, on boundaries too."""
    rng = np.random.default_rng(int(cell * 10))
    xs = (np.arange(int(1000 / cell)) + 0.5) * cell
    ys = xs.copy()
    gx, gy = np.meshgrid(xs, ys)
    centres = np.column_stack([gx.ravel(), gy.ravel()])
    on_boundary = 0
    for trial in range(60):
        verts = _random_polygon(rng, trial % 5)
        x, y = verts[:, 0], verts[:, 1]
        if abs(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 1e-9:
            continue  # zero area: the schema refuses it
        poly = Polygon(tuple(map(tuple, verts)))
        expected = poly.contains(centres).reshape(ys.size, xs.size)
        np.testing.assert_array_equal(poly.cells_inside(xs, ys), expected, err_msg=str(trial))
        # The dense reference agrees (on a sample): the fill keeps the closed-set convention.
        sample = rng.choice(centres.shape[0], 500, replace=False)
        np.testing.assert_array_equal(
            expected.ravel()[sample], dense_contains(verts, centres[sample])
        )
        on_boundary += int(trial % 5 == 4 and expected.any())
    assert on_boundary > 0


def test_many_polygons_on_a_million_cells_rasterise_in_seconds():
    """500 polygons of 1,000 vertices on 1,000 x 1,000 cells: the case that took ~49 s per
    polygon with per-point containment (issue 15); within the schema's crossing limit."""
    from driftfleet.workers.planning import PlanningSpec, Region, UniformField, rasterise

    from driftfleet import limits

    rng = np.random.default_rng(0)
    polygons = [
        star(1000, centre=tuple(rng.uniform(60, 940, 2)), r_in=15, r_out=40, seed=i)
        for i in range(500)
    ]
    crossings = sum(np.abs(np.diff(p[:, 1], append=p[:1, 1])).sum() + len(p) for p in polygons)
    assert crossings <= limits.MAX_POLYGON_ROW_CROSSINGS
    spec = PlanningSpec(
        Region(0, 0, 1000, 1000),
        1.0,
        8,
        UniformField((0.0, 0.0)),
        tuple(Polygon(tuple(map(tuple, p))) for p in polygons),
    )
    t0 = time.perf_counter()
    grid = rasterise(spec)
    elapsed = time.perf_counter() - t0
    assert grid.shape == (1000, 1000)
    assert 0.2 < grid.blocked.mean() < 0.8
    # A sample of cells checked against the point method.
    iy, ix = rng.integers(0, 1000, 2000), rng.integers(0, 1000, 2000)
    centres = np.column_stack([ix + 0.5, iy + 0.5])
    expected = np.zeros(2000, bool)
    for poly in spec.obstacles:
        expected |= poly.contains(centres)
    np.testing.assert_array_equal(grid.blocked[iy, ix], expected)
    assert elapsed < 20.0, elapsed  # ~2 s on the 2-core CI machine; generous for noise
