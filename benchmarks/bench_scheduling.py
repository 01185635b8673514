"""Scheduling benchmark: time windows, launch times and optional targets with prizes.

Instances are the paper-like missions of :mod:`benchmarks.bench_assignment` (random positions
in the 1 km square, travel times in the paper's linear drift field at 1 m/s) made scheduled:

* ``windows``: every other vehicle launches at 300 s; 60 % of the targets get a window opening
  at ``U(0.5, 2.5)`` times the fastest direct arrival and staying open ``U(600, 1800)`` s
  (a half of them without ``latest``); every target gets a service time ``U(0, 60)`` s;
* ``prizes``: the same launch times and service, 40 % of the targets optional with a prize
  ``U(50, 400)`` s (a leg is 100-300 s);
* ``both``: windows and prizes as above, drawn independently.

Small missions (10 targets, 3 vehicles, one capability) are compared with ``exact``; the
paper's sizes (50 targets, 10 vehicles, one capability) with a longer PyVRP run (``hgs`` with
4 times the time limit, the best known). For each algorithm the table gives the mean objective
over the reference (``ratio``), the mean prize lost, the mean number of targets skipped, the
mean runtime and how many instances it could not schedule (a heuristic reports
``infeasible`` for a window it failed to meet; ``exact`` and the references never fail here).

Run: ``python -m benchmarks.bench_scheduling [--scenarios N] [--quick]``; writes
``benchmarks/results/scheduling.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from driftfleet.workers.assignment import Problem, solve
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.errors import InfeasibleError

from benchmarks.bench_assignment import scenario

RESULTS = Path(__file__).resolve().parent / "results" / "scheduling.md"
VARIANTS = ("windows", "prizes", "both")
OBJECTIVES: tuple[Objective, ...] = ("total_time", "makespan")


def scheduled(base: Problem, variant: str, objective: Objective, seed: int) -> Problem:
    """``base`` with the launch times, service, windows and prizes of ``variant``."""
    rng = np.random.default_rng(1000 + seed)
    n, m = base.n_targets, base.n_vehicles
    release = np.where(np.arange(m) % 2 == 1, 300.0, 0.0)
    direct = (base.times[0, n:, :] + release[:, None]).min(axis=0)
    earliest, latest = np.zeros(n), np.full(n, np.inf)
    if variant in ("windows", "both"):
        timed = rng.random(n) < 0.6
        earliest = np.where(timed, direct * rng.uniform(0.5, 2.5, n), 0.0)
        closes = rng.random(n) < 0.5
        latest = np.where(timed & closes, earliest + rng.uniform(600, 1800, n), np.inf)
        latest = np.maximum(latest, direct)  # some vehicle can always make it directly
    prize = np.full(n, np.inf)
    if variant in ("prizes", "both"):
        prize = np.where(rng.random(n) < 0.4, rng.uniform(50, 400, n), np.inf)
    return replace(
        base,
        service=rng.uniform(0, 60, n),
        earliest=earliest,
        latest=latest,
        prize=prize,
        release=release,
        objective=objective,
    )


def run(scenarios: int, hgs_limit: float, large: int) -> list[dict[str, Any]]:
    rows = []
    sizes: list[tuple[int, int, str, dict[str, Any]]] = [(10, 3, "exact", {"max_targets": 12})]
    if large:
        sizes.append((large, 10, "hgs", {"time_limit": 4 * hgs_limit}))
    algorithms = [
        ("dtaa", {}),
        ("greedy", {}),
        ("hgs", {"time_limit": hgs_limit}),
        ("exact", {}),
    ]
    for n, m, ref_name, ref_opts in sizes:
        for variant in VARIANTS:
            for objective in OBJECTIVES:
                acc: dict[str, dict[str, list[float]]] = {}
                for seed in range(scenarios):
                    problem = scheduled(scenario(n, m, 1, seed), variant, objective, seed)
                    ref = solve(problem, ref_name, seed=seed, options=ref_opts)
                    for name, opts in algorithms:
                        if name == "exact" and n > 12:
                            continue
                        a = acc.setdefault(
                            name, {"ratio": [], "lost": [], "skipped": [], "time": [], "fail": []}
                        )
                        t0 = time.perf_counter()
                        try:
                            s = solve(problem, name, seed=seed, options=opts)
                        except InfeasibleError:
                            a["fail"].append(1.0)
                            continue
                        a["time"].append(time.perf_counter() - t0)
                        a["ratio"].append(s.objective / ref.objective)
                        a["lost"].append(s.prizes_lost)
                        a["skipped"].append(len(s.skipped))
                for name, a in acc.items():
                    rows.append(
                        {
                            "n": n,
                            "m": m,
                            "variant": variant,
                            "objective": objective,
                            "reference": "exact" if ref_name == "exact" else "hgs 4x",
                            "algorithm": name,
                            "ratio": float(np.mean(a["ratio"])) if a["ratio"] else float("nan"),
                            "lost": float(np.mean(a["lost"])) if a["lost"] else float("nan"),
                            "skipped": float(np.mean(a["skipped"])) if a["skipped"] else 0.0,
                            "time": float(np.mean(a["time"])) if a["time"] else float("nan"),
                            "fail": int(sum(a["fail"])),
                        }
                    )
                    print(rows[-1], flush=True)
    return rows


def table(rows: list[dict[str, Any]], scenarios: int, hgs_limit: float) -> str:
    lines = [
        "# Scheduling benchmark",
        "",
        f"`python -m benchmarks.bench_scheduling --scenarios {scenarios}"
        f"{' --quick' if hgs_limit < 1 else ''}`; {platform.processor() or platform.machine()},"
        f" {os.cpu_count()} cores; hgs time limit {hgs_limit:g} s per instance.",
        "",
        "| n | m | variant | objective | reference | algorithm | objective / reference | "
        "prize lost (s) | skipped | runtime (s) | failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['m']} | {r['variant']} | {r['objective']} | {r['reference']} | "
            f"{r['algorithm']} | {r['ratio']:.3f} | {r['lost']:.0f} | {r['skipped']:.1f} | "
            f"{r['time']:.3f} | {r['fail']}/{scenarios} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="hgs 0.5 s, small missions only")
    parser.add_argument("--large", type=int, default=50, help="targets of the paper-size rows")
    args = parser.parse_args()
    limit = 0.5 if args.quick else 1.0
    rows = run(args.scenarios, limit, 0 if args.quick else args.large)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(table(rows, args.scenarios, limit))
    print(RESULTS.read_text())


if __name__ == "__main__":
    main()
