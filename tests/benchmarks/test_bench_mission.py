"""The mission benchmark's pieces on a tiny instance (the full run takes minutes)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from benchmarks.bench_mission import run_one, tables
from tests.assignment.instances import random_problem


def test_rows_and_tables() -> None:
    base = random_problem(6, 2, 1, seed=0)
    served = replace(base, service=np.full(6, 120.0))
    rows = []
    for objective in ("total_time", "makespan"):
        for algorithm in ("exact", "hgs", "dtaa", "ga"):
            problem = replace(served, objective=objective, endurance=np.full(2, 1e5))
            opts = {"max_iterations": 100} if algorithm == "hgs" else {}
            row = run_one(problem, algorithm, opts)
            row.update(
                group="tiny",
                index=0,
                objective_kind=objective,
                algorithm=algorithm,
                free_total=1.0,
                free_makespan=1.0,
            )
            rows.append(row)
    assert [r["status"] for r in rows if r["algorithm"] == "ga"] == ["refused"] * 2
    tight = run_one(replace(served, endurance=np.full(2, 10.0)), "dtaa", {})
    assert tight["status"] == "proven infeasible"
    text = tables(rows)
    assert "| tiny | makespan | hgs | 1/1 |" in text
    assert "| tiny | total_time | ga | refused |" in text
    assert "| tiny (1) |" in text  # the trade-off row
