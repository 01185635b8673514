"""The study's runs and their summary per (n, |A|, algorithm): columns and aggregation."""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

RUN_COLUMNS = (
    "n",
    "heterogeneity",
    "index",
    "algorithm",
    "objective",
    "lower_bound",
    "paper_lower_bound",
    "q",
    "paper_q",
    "time_s",
    "cost_matrix_s",
    "seed",
    "status",
)
SUMMARY_COLUMNS = (
    "n",
    "heterogeneity",
    "algorithm",
    "mean_paper_q",
    "var_paper_q",
    "mean_q",
    "var_q",
    "mean_time_s",
    "mean_cost_matrix_s",
    "scenarios",
    "paper_q_below_1",
)


def summarise(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per ``(n, |A|, algorithm)``: means and (population) variances over the scenarios that
    solved; ``scenarios`` counts them and ``paper_q_below_1`` those whose objective beats the
    paper's "lower bound". NaN where none did (e.g. ``exact`` out of range)."""
    groups: dict[tuple[int, int, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["n"], row["heterogeneity"], row["algorithm"]), []).append(row)
    out = []
    for (n, a, algorithm), group in groups.items():
        ok = [r for r in group if r["status"] == "ok"]

        def col(name: str, ok: list[dict[str, Any]] = ok) -> np.ndarray:
            return np.array([r[name] for r in ok], dtype=float)

        def stat(values: np.ndarray, fn: Any) -> float:
            return float(fn(values)) if values.size else math.nan

        out.append(
            {
                "n": n,
                "heterogeneity": a,
                "algorithm": algorithm,
                "mean_paper_q": stat(col("paper_q"), np.mean),
                "var_paper_q": stat(col("paper_q"), np.var),
                "mean_q": stat(col("q"), np.mean),
                "var_q": stat(col("q"), np.var),
                "mean_time_s": stat(col("time_s"), np.mean),
                "mean_cost_matrix_s": float(np.mean([r["cost_matrix_s"] for r in group])),
                "scenarios": len(ok),
                "paper_q_below_1": int(np.sum(col("paper_q") < 1.0)),
            }
        )
    return out
