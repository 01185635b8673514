"""Assignment benchmark: time and quality of every algorithm on the paper's instance sizes.

Instances: n = 50, 70, 90 targets and m = 10 vehicles, |A| = 1 and 10 capabilities, random
positions in the paper's 1 km square, straight-line travel times in its linear drift field
``1e-3 [0.3x + 0.2y, -0.2x + 0.3y]`` with v = 1 m/s (the current of a leg is approximated by
the mean current of its endpoints, which keeps the costs asymmetric; the real path planner is
not needed to compare assignment algorithms). Each target demands one random capability, and a
second one with probability 0.3 when |A| > 1.

For each algorithm the table gives the mean assignment time, the time relative to DTAA in the
same run, the mean q (objective over the certified lower bound), the paper's q (over the
extended-Prim bound) and the mean objective relative to a long PyVRP run (30 s; 2 s with
``--quick``) on the same scenario. The paper's Table 2 times (Matlab, i5-4590) are shown for
reference only.

Run: ``python -m benchmarks.bench_assignment [--quick] [--scenarios N]``; writes
``benchmarks/results/assignment.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
from driftfleet.workers.assignment import Problem, solve
from driftfleet.workers.assignment.hgs import DEFAULT_TIME_LIMIT

from benchmarks.drift_costs import drift_times

RESULTS = Path(__file__).resolve().parent / "results" / "assignment.md"
# Paper, Table 2: mean assignment time (s) at |A| = 1 and 10.
PAPER_TIME = {
    ("ga", 50, 1): 37.04,
    ("ga", 50, 10): 72.74,
    ("greedy", 50, 1): 0.08,
    ("greedy", 50, 10): 0.29,
    ("dtaa", 50, 1): 0.19,
    ("dtaa", 50, 10): 0.82,
    ("ga", 70, 1): 65.06,
    ("ga", 70, 10): 156.09,
    ("greedy", 70, 1): 0.12,
    ("greedy", 70, 10): 0.40,
    ("dtaa", 70, 1): 0.29,
    ("dtaa", 70, 10): 1.25,
    ("ga", 90, 1): 104.55,
    ("ga", 90, 10): 273.92,
    ("greedy", 90, 1): 0.15,
    ("greedy", 90, 10): 0.53,
    ("dtaa", 90, 1): 0.38,
    ("dtaa", 90, 10): 4.40,
}


def scenario(n: int, m: int, n_caps: int, seed: int) -> Problem:
    """One random benchmark instance (see the module docstring)."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 1000.0, size=(n + m, 2))
    caps = [f"A{i}" for i in range(n_caps)]
    vcaps = [caps[k % n_caps] for k in range(m)]  # every capability has a vehicle
    rng.shuffle(vcaps)
    demands = []
    for _ in range(n):
        d = [caps[int(rng.integers(n_caps))]]
        if n_caps > 1 and rng.random() < 0.3:
            extra = caps[int(rng.integers(n_caps))]
            if extra not in d:
                d.append(extra)
        demands.append(tuple(d))
    return Problem(
        times=drift_times(pts)[None, :, :n],
        target_ids=tuple(f"T{i + 1}" for i in range(n)),
        vehicle_ids=tuple(f"V{k + 1}" for k in range(m)),
        demands=tuple(demands),
        capabilities=tuple(vcaps),
        profiles=np.zeros(m, dtype=np.int64),
        vehicle_positions=pts[n:],
        communication_range=None,
    )


def run(sizes: list[int], scenarios: int, ref_budget: float) -> list[dict[str, Any]]:
    rows = []
    runs = [
        ("dtaa", "dtaa", None),
        ("greedy", "greedy", None),
        ("ga", "ga", None),
        (f"hgs ({DEFAULT_TIME_LIMIT:g} s default)", "hgs", None),
        (f"hgs ({ref_budget:g} s reference)", "hgs", {"time_limit": ref_budget}),
    ]
    for n in sizes:
        for n_caps in (1, 10):
            stats: dict[str, dict[str, list[float]]] = {
                label: {"time": [], "q": [], "paper_q": [], "obj": []} for label, _, _ in runs
            }
            for s in range(scenarios):
                problem = scenario(n, 10, n_caps, seed=1000 * n + 10 * n_caps + s)
                for label, algorithm, options in runs:
                    sol = solve(problem, algorithm, seed=s, options=options)
                    stats[label]["time"].append(sol.runtime_s)
                    stats[label]["q"].append(sol.q)
                    stats[label]["paper_q"].append(sol.paper_q)
                    stats[label]["obj"].append(sol.objective)
            ref = np.array(stats[runs[-1][0]]["obj"])
            base_time = float(np.mean(stats["dtaa"]["time"]))
            for label, algorithm, _ in runs:
                st = stats[label]
                mean_time = float(np.mean(st["time"]))
                rows.append(
                    {
                        "instance": f"n{n}m10",
                        "A": n_caps,
                        "algorithm": label,
                        "time": mean_time,
                        "time_vs_dtaa": mean_time / base_time,
                        "q": float(np.mean(st["q"])),
                        "paper_q": float(np.mean(st["paper_q"])),
                        "obj_vs_ref": float(np.mean(np.array(st["obj"]) / ref)),
                        "paper_time": PAPER_TIME.get((algorithm, n, n_caps)),
                    }
                )
                print(_line(rows[-1]), flush=True)
    return rows


HEADER = (
    "| instance | \\|A\\| | algorithm | time (s) | time / dtaa | q | paper_q "
    "| objective / hgs-ref | paper Table 2 time (s) |\n"
    "|---|---:|---|---:|---:|---:|---:|---:|---:|"
)


def _line(row: dict[str, Any]) -> str:
    paper = row["paper_time"]
    return (
        f"| {row['instance']} | {row['A']} | {row['algorithm']} | {row['time']:.4f} "
        f"| {row['time_vs_dtaa']:.2f} | {row['q']:.4f} | {row['paper_q']:.4f} "
        f"| {row['obj_vs_ref']:.4f} | {'' if paper is None else f'{paper:.2f}'} |"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n50 only, 2 s hgs reference")
    parser.add_argument("--scenarios", type=int, default=None, help="scenarios per instance")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    sizes = [50] if args.quick else [50, 70, 90]
    scenarios = args.scenarios or (2 if args.quick else 3)
    ref_budget = 2.0 if args.quick else 30.0
    command = "python -m benchmarks.bench_assignment" + (" --quick" if args.quick else "")
    if args.scenarios:
        command += f" --scenarios {args.scenarios}"
    print(HEADER)
    t0 = time.perf_counter()
    rows = run(sizes, scenarios, ref_budget)
    text = "\n".join(
        [
            "# Assignment benchmark",
            "",
            f"Command: `{command}`; {scenarios} random scenarios per instance (m = 10, "
            "Euclidean-plus-drift asymmetric costs, see the module docstring); means over "
            f"scenarios. Machine: {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} CPUs, Python {platform.python_version()}; total "
            f"{time.perf_counter() - t0:.0f} s.",
            "",
            "q = objective / certified lower bound (max of Chu-Liu/Edmonds arborescence and "
            "assignment bound); paper_q = objective / extended-Prim bound (Algorithm 1, not "
            "certified with asymmetric costs). Times are assignment only, bounds excluded. "
            f"`time / dtaa` and `objective / hgs-ref` use DTAA and the {ref_budget:g} s PyVRP "
            "run of the same scenarios as baselines. The paper's times were measured on "
            "different hardware (Matlab, i5-4590) and are for orientation only.",
            "",
            HEADER,
            *(_line(r) for r in rows),
            "",
        ]
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"\nwritten to {args.out}")


if __name__ == "__main__":
    main()
