"""Cost-matrix speed and stencil accuracy of ``workers.planning``.

Run ``python -m benchmarks.bench_planning`` (cells of 10, 5 and 2 m) or ``--quick`` (10 m
only, a CI smoke run). For each cell size and stencil it times the whole pipeline
(``cost_matrix``: raster, edge weights, joins, Dijkstra, matrix) for 100 points (90 targets
and 10 vehicles, the paper's largest instance) on the paper's field and obstacles, and
divides by scipy's ``dijkstra`` alone on the same graph in the same run: the call the
pipeline has to make (reversed graph, one source per target, with predecessors for routes).
The naive alternative, forward runs from all 100 nodes, is timed too. Times are minima over
repeats; the ratio is the median over repeats of back-to-back (pipeline, raw) pairs in
alternating order, which is robust to other load on a shared machine.

The oracle error is measured on the grid (10 m cells) in a uniform current of 0.54 v:
the worst and mean excess of the graph time over the closed-form optimum over 7 current
orientations and 180 courses, centre to centre at 400 m.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
import scipy
from driftfleet.workers.planning import (
    LinearField,
    PlanningSpec,
    Rectangle,
    Region,
    UniformField,
    build_graph,
    cost_matrix,
    rasterise,
    target_fields,
    times_from,
)
from driftfleet.workers.planning.obstacles import inside_any
from scipy.sparse.csgraph import dijkstra

REGION = Region(0, 0, 1000, 1000)
PAPER_FIELD = LinearField(((3e-4, 2e-4), (-2e-4, 3e-4)))
PAPER_OBSTACLES = (
    Rectangle((150, 300), (100, 120)),
    Rectangle((400, 420), (350, 500)),
    Rectangle((600, 750), (600, 620)),
)
N_TARGETS, N_VEHICLES = 90, 10
CELL_SIZES = (10.0, 5.0, 2.0)
STENCILS = (8, 16, 32)
REPEATS = {10.0: 7, 5.0: 5, 2.0: 3}
GOAL_RATIO = 1.2
DEFAULT_OUT = Path(__file__).parent / "results" / "planning.md"
QUICK_OUT = Path(__file__).parent / "results" / "planning-quick.md"


def paper_points(spec: PlanningSpec, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """90 targets and 10 vehicles, uniform in the region, outside obstacles and blocked cells."""
    rng = np.random.default_rng(seed)
    grid = rasterise(spec)
    pts = rng.uniform(0, 1000, (4 * (N_TARGETS + N_VEHICLES), 2))
    pts = pts[~inside_any(spec.obstacles, pts) & (grid.vertex_of(pts) >= 0)]
    pts = pts[: N_TARGETS + N_VEHICLES]
    return pts[:N_TARGETS], pts[N_TARGETS:]


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def time_case(cell: float, stencil: int, repeats: int) -> dict[str, float]:
    """Minimum wall times (s) of the pipeline and of the raw Dijkstra calls."""
    spec = PlanningSpec(REGION, cell, stencil, PAPER_FIELD, PAPER_OBSTACLES, "stencil")
    targets, vehicles = paper_points(spec)
    speeds = [1.0] * N_VEHICLES
    best = {"pipeline": np.inf, "build": np.inf, "raw": np.inf, "naive": np.inf}
    graph = build_graph(spec, 1.0)
    target_cells = graph.vertex_of(targets)
    all_cells = graph.vertex_of(np.vstack([targets, vehicles]))

    def raw(g=graph):
        return dijkstra(
            g.reverse_csr, directed=True, indices=target_cells, return_predecessors=True
        )

    def naive(g=graph):
        return dijkstra(g.csr, directed=True, indices=all_cells)

    def pipeline():
        return cost_matrix(spec, targets, vehicles, speeds)

    ratios = []
    for rep in range(repeats):
        # Pipeline and raw call back to back, in alternating order, so a load change on a
        # shared machine hits both sides of each ratio alike; the median ratio is reported.
        if rep % 2 == 0:
            t_pipe, t_raw = _timed(pipeline)[0], _timed(raw)[0]
        else:
            t_raw, t_pipe = _timed(raw)[0], _timed(pipeline)[0]
        ratios.append(t_pipe / t_raw)
        best["pipeline"] = min(best["pipeline"], t_pipe)
        best["raw"] = min(best["raw"], t_raw)
        best["build"] = min(best["build"], _timed(lambda: build_graph(spec, 1.0))[0])
        best["naive"] = min(best["naive"], _timed(naive)[0])
    best["ratio"] = float(np.median(ratios))
    best["n_free"] = graph.n_free
    best["edges"] = graph.csr.nnz
    return best


def oracle_time(d: np.ndarray, w: np.ndarray, v: float) -> np.ndarray:
    """Smallest positive root of ``(w.w - v^2) T^2 - 2 (d.w) T + d.d = 0``, rows of ``d``."""
    a = float(w @ w - v * v)
    b = -2.0 * (d @ w)
    c = np.einsum("ij,ij->i", d, d)
    disc = np.sqrt(b * b - 4 * a * c)
    # a < 0 for |w| < v: the positive root is (-b - disc) / (2a).
    return (-b - disc) / (2 * a)


def oracle_error(stencil: int, ratio: float = 0.54, cell: float = 10.0) -> tuple[float, float]:
    """Worst and mean relative excess of grid times over the closed-form optimum."""
    v = 1.0
    src = np.array([505.0, 505.0])
    ang = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    targets = src + 400.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    targets = np.floor(targets / cell) * cell + cell / 2
    excess = []
    for phi in np.linspace(0, np.pi / 4, 7):
        w = ratio * v * np.array([np.cos(phi), np.sin(phi)])
        spec = PlanningSpec(REGION, cell, stencil, UniformField(tuple(w)))
        g = build_graph(spec, v)
        t = times_from(g, target_fields(g, targets), src[None])[0]
        excess.append(t / oracle_time(targets - src, w, v) - 1)
    e = np.concatenate(excess)
    return float(e.max()), float(e.mean())


def run(cells: tuple[float, ...]) -> str:
    """Measure everything and return the markdown report."""
    lines = [
        "# Planning benchmark",
        "",
        f"numpy {np.__version__}, scipy {scipy.__version__}, Python {platform.python_version()}, "
        f"{platform.machine()}. Paper's field 1e-3 [0.3x+0.2y, -0.2x+0.3y], region [0,1000]^2, "
        f"three obstacles, {N_TARGETS} targets + {N_VEHICLES} vehicles, v = 1 m/s. Times are "
        "minima over repeats (s); pipeline / raw is the median ratio of back-to-back pairs. "
        "*raw* = scipy `dijkstra` alone on the same graph: reversed, "
        f"{N_TARGETS} sources, with predecessors (what the pipeline must compute); *naive* = "
        f"forward runs from all {N_TARGETS + N_VEHICLES} nodes, distances only. Goal: "
        f"pipeline / raw <= {GOAL_RATIO}.",
        "",
        "| cell (m) | stencil | free cells | edges | build (s) | pipeline (s) | raw dijkstra (s) "
        "| pipeline / raw (median pair) | min / min | naive n+m runs (s) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for cell in cells:
        for stencil in STENCILS:
            r = time_case(cell, stencil, REPEATS[cell])
            lines.append(
                f"| {cell:g} | {stencil} | {r['n_free']:,} | {r['edges']:,} | {r['build']:.3f} "
                f"| {r['pipeline']:.3f} | {r['raw']:.3f} | {r['ratio']:.2f} "
                f"| {r['pipeline'] / r['raw']:.2f} "
                f"| {r['naive']:.3f} |"
            )
            print(lines[-1], flush=True)
    lines += [
        "",
        "Oracle error (uniform current |w| = 0.54 v, 10 m cells, centre to centre, 400 m; "
        "7 current orientations x 180 courses):",
        "",
        "| stencil | worst excess over optimum | mean excess |",
        "|---:|---:|---:|",
    ]
    for stencil in STENCILS:
        worst, mean = oracle_error(stencil)
        lines.append(f"| {stencil} | {100 * worst:.2f} % | {100 * mean:.2f} % |")
        print(lines[-1], flush=True)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 m cells only (CI smoke)")
    parser.add_argument("--out", type=Path, default=None, help="markdown file to write")
    args = parser.parse_args(argv)
    cells = CELL_SIZES[:1] if args.quick else CELL_SIZES
    out = args.out or (QUICK_OUT if args.quick else DEFAULT_OUT)
    report = run(cells)
    print()
    print(report)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report)
    print(f"written to {out}")


if __name__ == "__main__":
    main()
