"""Planner accuracy against continuous optima, and cost, for each planner (any-angle, stencil
8/16/32) at 10 m and 5 m cells; times as ratios to stencil 16 measured in the same run.

    python -m benchmarks.bench_planners [--repeats 3] [--out benchmarks/results/planners.md]

* *uniform*: closed-form optimum, |w|/v in {0.3, 0.54, 0.9}, 5 current directions x 72
  courses (exact points 170 m from the target);
* *paper*: the paper's linear field (no obstacles), shooting Zermelo extremals
  (``benchmarks.zermelo``) for 16 random pairs;
* *cost*: ``runtime_s.cost_matrix`` of the whole pipeline on the paper's field and obstacles,
  50 targets and 10 vehicles, with 250 x 250 cells (4 m) and at 10 m / 5 m cells, and the
  peak of traced memory (numpy arrays; numba's O(cells) scratch is not traced) at 4 m;
* *compile*: the numba kernels' first call in a fresh process with an empty cache, and again
  with the cache filled (what a user waits for once, then on every start).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.zermelo import linear_time, uniform_time

PAPER_GRADIENT = ((3e-4, 2e-4), (-2e-4, 3e-4))
PLANNERS = (("anyangle", 16), ("stencil", 8), ("stencil", 16), ("stencil", 32))


def _label(planner: str, stencil: int) -> str:
    return "anyangle" if planner == "anyangle" else f"stencil {stencil}"


def _leg_times(g: Any, sources: np.ndarray, targets: np.ndarray, direction: str) -> np.ndarray:
    """``(s, k)`` leg times by the targets' time-to-go searches ("to", the matrix columns) or
    the sources' forward searches ("from", any-angle: the vehicles' rows)."""
    from driftfleet.workers.planning import origin_fields, target_fields, times_from, times_to

    if direction == "to":
        return times_from(g, target_fields(g, targets), sources)
    return times_to(g, origin_fields(g, sources), targets)


def uniform_errors(planner: str, stencil: int, cell: float, direction: str = "to") -> np.ndarray:
    from driftfleet.workers.planning import PlanningSpec, Region, UniformField, build_planner

    target = np.array([203.0, 198.0])
    courses = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    sources = target - 170.0 * np.column_stack([np.cos(courses), np.sin(courses)])
    out = []
    for ratio in (0.3, 0.54, 0.9):
        for ang in (0.0, 0.4, 1.1, 2.6, 4.0):
            w = ratio * np.array([np.cos(ang), np.sin(ang)])
            spec = PlanningSpec(
                Region(0, 0, 400, 400), cell, stencil, UniformField(tuple(w)), (), planner
            )
            g = build_planner(spec, 1.0)
            got = _leg_times(g, sources, target[None], direction)[:, 0]
            want = np.array([uniform_time(target - s, w, 1.0) for s in sources])
            out.append(got / want - 1)
    return np.concatenate(out)


def paper_errors(
    planner: str,
    stencil: int,
    cell: float,
    pairs: np.ndarray,
    want: np.ndarray,
    direction: str = "to",
) -> np.ndarray:
    from driftfleet.workers.planning import LinearField, PlanningSpec, Region, build_planner

    spec = PlanningSpec(
        Region(0, 0, 1000, 1000), cell, stencil, LinearField(PAPER_GRADIENT), (), planner
    )
    g = build_planner(spec, 1.0)
    got = np.diag(_leg_times(g, pairs[:, 0], pairs[:, 1], direction))
    return got / want - 1


def pipeline_seconds(planner: str, stencil: int, cell: float) -> float:
    from driftfleet.schemas.jobs import JobRequest
    from driftfleet.workers import pipeline
    from driftfleet.workers.pipeline.graphs import clear_graphs

    from driftfleet.paper.scenarios import paper_scenario

    scenario = paper_scenario(50, 10, 0, 0, cell, stencil, None)
    scenario["grid"]["planner"] = planner
    request = JobRequest.model_validate({"scenario": scenario, "algorithm": "greedy"})
    clear_graphs()  # a cold matrix: nothing planned in this process before
    result = pipeline.solve_request(request, pipeline.Context())
    return float(result["summary"]["runtime_s"]["cost_matrix"])


def peak_megabytes(planner: str, stencil: int, cell: float) -> float:
    """Peak of traced (numpy / Python) memory during one cold pipeline run, MB."""
    tracemalloc.start()
    try:
        pipeline_seconds(planner, stencil, cell)
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


_COMPILE = """
import time, numpy as np
t0 = time.perf_counter()
from driftfleet.workers.planning import LinearField, PlanningSpec, Region, cost_matrix
spec = PlanningSpec(Region(0, 0, 100, 100), 10.0, 16, LinearField(((1e-3, 0), (0, 1e-3))))
cost_matrix(spec, np.array([[55.0, 55.0]]), np.array([[5.0, 5.0]]), [1.0])
print(time.perf_counter() - t0)
"""


def compile_seconds() -> tuple[float, float]:
    """(first call with an empty cache, first call with the cache filled), fresh processes."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
        runs = [
            float(
                subprocess.run(
                    [sys.executable, "-c", _COMPILE],
                    env=env,
                    check=True,
                    capture_output=True,
                    text=True,
                ).stdout
            )
            for _ in range(2)
        ]
    return runs[0], runs[1]


def run(repeats: int) -> str:
    rng = np.random.default_rng(0)
    pairs = rng.uniform(20, 980, (16, 2, 2))
    want = np.array([linear_time(np.array(PAPER_GRADIENT), s, t, 1.0) for s, t in pairs])
    cold, warm = compile_seconds()
    lines = [
        "| cell (m) | planner | uniform worst | uniform mean | paper worst | paper mean | "
        "below optimum (worst) | cost matrix (s) | / stencil 16 |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    cost_rows: list[str] = []
    for cell in (10.0, 5.0):
        times: dict[str, list[float]] = {}
        for _ in range(repeats):  # interleaved, so load on the machine hits every planner
            for planner, stencil in PLANNERS:
                times.setdefault(_label(planner, stencil), []).append(
                    pipeline_seconds(planner, stencil, cell)
                )
        base = statistics.median(times["stencil 16"])
        for planner, stencil in PLANNERS:
            u = uniform_errors(planner, stencil, cell)
            p = paper_errors(planner, stencil, cell, pairs, want)
            finite = np.concatenate([u[np.isfinite(u)], p[np.isfinite(p)]])
            t = statistics.median(times[_label(planner, stencil)])
            lines.append(
                f"| {cell:g} | {_label(planner, stencil)} | {100 * np.max(u):.2f} % | "
                f"{100 * np.mean(u):.2f} % | {100 * np.max(p):.2f} % | {100 * np.mean(p):.2f} % | "
                f"{100 * min(0.0, float(np.min(finite))):.3f} % | {t:.3f} | {t / base:.2f} |"
            )
            if planner == "anyangle":  # the vehicles' rows: forward searches, same errors?
                u = uniform_errors(planner, stencil, cell, "from")
                p = paper_errors(planner, stencil, cell, pairs, want, "from")
                finite = np.concatenate([u[np.isfinite(u)], p[np.isfinite(p)]])
                lines.append(
                    f"| {cell:g} | anyangle, forward (vehicle rows) | {100 * np.max(u):.2f} % | "
                    f"{100 * np.mean(u):.2f} % | {100 * np.max(p):.2f} % | "
                    f"{100 * np.mean(p):.2f} % | "
                    f"{100 * min(0.0, float(np.min(finite))):.3f} % | (in the row above) | |"
                )
    ratios = []
    for _ in range(repeats):
        a = pipeline_seconds("anyangle", 16, 4.0)
        s = pipeline_seconds("stencil", 16, 4.0)
        ratios.append((a, s))
    med_a = statistics.median(r[0] for r in ratios)
    med_s = statistics.median(r[1] for r in ratios)
    cost_rows.append(
        f"250 x 250 cells (4 m), 50 targets, 10 vehicles, paper field and obstacles: "
        f"anyangle {med_a:.3f} s, stencil 16 {med_s:.3f} s (medians of {repeats}); "
        f"ratio of medians {med_a / med_s:.2f}, median of pair ratios "
        f"{statistics.median(a / s for a, s in ratios):.2f}."
    )
    cost_rows.append(
        f"Peak traced memory of one run at 4 m: anyangle "
        f"{peak_megabytes('anyangle', 16, 4.0):.0f} MB, stencil 16 "
        f"{peak_megabytes('stencil', 16, 4.0):.0f} MB."
    )
    cost_rows.append(
        f"numba first call in a fresh process: {cold:.1f} s with an empty cache (compiling), "
        f"{warm:.1f} s with the cache filled (imports included)."
    )
    return "\n".join(lines) + "\n\n" + "\n\n".join(cost_rows) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default="benchmarks/results/planners.md")
    a = parser.parse_args(argv)
    started = time.perf_counter()
    text = run(a.repeats)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(text)
    print(text)
    print(f"({time.perf_counter() - started:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
