"""Every core in one job: the cost matrix on 1 thread against ``--threads`` threads.

    python -m benchmarks.bench_threads [--repeats 5] [--threads 2] [--cell 4]

The job: the paper's field and obstacles, 250 x 250 cells (4 m), 50 targets and 10 vehicles
(two speeds), any-angle planner, through ``planning.cost_matrix``. Runs alternate (1, N, 1,
N, ...) in one process after a warm-up call, so a busy machine slows both alike; the ratio
is reported from the minima (the least disturbed runs) and as the median of the pairs. The
matrices of every run are checked equal bit for bit. Also the stencil planner, whose scipy
Dijkstra holds the GIL (its ratio shows it). "CPU s per wall s" is the process's CPU time
over the wall time of the threaded runs: near the thread count when the threads really ran
side by side; on a machine shared with other work it is what the scheduler granted. "In
threaded kernels" is the share of a one-thread run's CPU time inside the pieces shared out
over threads, and "Amdahl bound" the speed-up it allows on an idle machine.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

PAPER_GRADIENT = ((3e-4, 2e-4), (-2e-4, 3e-4))


def job(cell: float = 4.0, planner: str = "anyangle", n: int = 50, m: int = 10) -> tuple:
    """``(spec, targets, vehicles, speeds)`` of the benchmark job (seeded)."""
    from driftfleet.workers.planning import (
        LinearField,
        PlanningSpec,
        Rectangle,
        Region,
        rasterise,
    )

    spec = PlanningSpec(
        Region(0, 0, 1000, 1000),
        cell,
        16,
        LinearField(PAPER_GRADIENT),
        (
            Rectangle((150, 300), (100, 120)),
            Rectangle((400, 420), (350, 500)),
            Rectangle((600, 750), (600, 620)),
        ),
        planner,
    )
    grid = rasterise(spec)
    rng = np.random.default_rng(2019)
    points = rng.uniform(20, 980, (4 * (n + m), 2))
    points = points[grid.vertex_of(points) >= 0][: n + m]
    speeds = np.where(np.arange(m) % 2 == 0, 1.0, 1.5)
    return spec, points[:n], points[n:], speeds


def timed(args: tuple, threads: int) -> tuple[float, float, np.ndarray]:
    """Wall seconds, CPU seconds of the process (all threads) and the matrix."""
    from driftfleet.workers.planning import cost_matrix

    spec, targets, vehicles, speeds = args
    started, cpu = time.perf_counter(), time.process_time()
    cm = cost_matrix(spec, targets, vehicles, speeds, threads=threads)
    return time.perf_counter() - started, time.process_time() - cpu, cm.times


def parallel_fraction(args: tuple) -> float:
    """Share of a one-thread run's CPU time spent in the pieces `parallel.run_pieces` shares
    out (the GIL-free kernels): Amdahl's law then bounds the speed-up on ``N`` threads by
    ``1 / (1 - f + f / N)``, a figure a busy machine does not distort."""
    from driftfleet.workers.planning import anyangle

    inside = [0.0]
    original = anyangle.run_pieces

    def timed_pieces(*a: Any, **k: Any) -> None:
        started = time.process_time()
        try:
            original(*a, **k)
        finally:
            inside[0] += time.process_time() - started

    anyangle.run_pieces = timed_pieces
    try:
        _, cpu, _ = timed(args, 1)
    finally:
        anyangle.run_pieces = original
    return inside[0] / cpu


def compare(planner: str, cell: float, threads: int, repeats: int) -> str:
    args = job(cell, planner)
    _, _, reference = timed(args, 1)  # compiles or loads the kernels; not counted
    f = parallel_fraction(args)
    one: list[float] = []
    many: list[float] = []
    busy: list[float] = []
    for _ in range(repeats):
        for count, into in ((1, one), (threads, many)):
            seconds, cpu, times = timed(args, count)
            if not np.array_equal(times, reference):
                raise AssertionError(f"{planner}: {count} threads changed the matrix")
            into.append(seconds)
            if count == threads:
                busy.append(cpu / seconds)
    pairs = [a / b for a, b in zip(one, many, strict=True)]
    ny, nx = args[0].shape
    return (
        f"| {planner} | {ny} x {nx} | {min(one):.3f} / {statistics.median(one):.3f} | "
        f"{min(many):.3f} / {statistics.median(many):.3f} | {min(one) / min(many):.2f} | "
        f"{statistics.median(pairs):.2f} | {max(busy):.2f} | {100 * f:.1f} % | "
        f"{1 / (1 - f + f / threads):.2f} | yes |"
    )


def run(repeats: int, threads: int, cell: float, planners: list[str]) -> str:
    lines = [
        f"Cost matrix, 50 targets, 10 vehicles (2 speeds), paper field; 1 vs {threads} threads, "
        f"{repeats} alternated repeats (min / median seconds).",
        "",
        f"| planner | cells | 1 thread (s) | {threads} threads (s) | speed-up of minima | "
        "median pair speed-up | CPU s per wall s (max) | in threaded kernels | Amdahl bound | "
        "bit for bit |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [compare(p, cell, threads, repeats) for p in planners]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--cell", type=float, default=4.0, help="cell size, m (4: 250 x 250)")
    parser.add_argument("--planner", action="append", help="anyangle, stencil (default both)")
    parser.add_argument("--out", default=None, help="also write the table here")
    a = parser.parse_args(argv)
    text = run(a.repeats, a.threads, a.cell, a.planner or ["anyangle", "stencil"])
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
