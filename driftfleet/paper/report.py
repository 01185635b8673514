"""Tables and figures of the Section 7 study (``driftfleet.paper.study``): CSV, JSON, markdown, PNG.

Missing values (NaN: an algorithm that could not run) are ``n/a`` in CSV and markdown and
``null`` in JSON. Figures use matplotlib's Agg backend, so no display is needed.

``python -m driftfleet.paper.report DIR`` rebuilds the summary, tables and figures of a study
from its ``runs.csv`` (and the settings kept in ``summary.json``) without rerunning it.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from driftfleet.paper.reference import PAPER_MACHINE, PAPER_TIME_S, PAPER_VAR_Q
from driftfleet.paper.summary import RUN_COLUMNS, SUMMARY_COLUMNS, summarise

LABELS = {
    "dtaa": "DTAA",
    "ga": "GA",
    "greedy": "GTAA (greedy)",
    "hgs": "HGS (PyVRP)",
    "exact": "exact",
}
COLOURS = {
    "dtaa": "tab:blue",
    "ga": "tab:red",
    "greedy": "tab:green",
    "hgs": "tab:purple",
    "exact": "black",
}


def _missing(x: Any) -> bool:
    return isinstance(x, float) and not math.isfinite(x)


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Rows as CSV with a header; floats at full precision, NaN as ``n/a``."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for row in rows:
            w.writerow(["n/a" if _missing(row[c]) else row[c] for c in columns])
    return path


def write_json(path: Path, summary: Sequence[dict[str, Any]], meta: dict[str, Any]) -> Path:
    """``{"meta": ..., "summary": [...]}`` with NaN as ``null``."""
    clean = [{k: None if _missing(v) else v for k, v in row.items()} for row in summary]
    path.write_text(json.dumps({"meta": meta, "summary": clean}, indent=1) + "\n")
    return path


def _fmt(x: float | None, digits: int) -> str:
    return "n/a" if x is None or _missing(x) else f"{x:.{digits}f}"


def _ratio(ours: float, theirs: float | None) -> str:
    if theirs is None or _missing(ours) or theirs == 0:
        return "—"
    return f"{ours / theirs:.3g}"


def summary_table(summary: Sequence[dict[str, Any]]) -> list[str]:
    """One compact markdown table: a row per (n, |A|), a column per algorithm holding
    ``mean paper q / mean q / mean time``."""
    algorithms = _algorithms(summary)
    cell = {(r["n"], r["heterogeneity"], r["algorithm"]): r for r in summary}
    lines = [
        "| n | \\|A\\| | "
        + " | ".join(LABELS.get(a, a) for a in algorithms)
        + " | cost matrix (s) |",
        "|---:|---:|" + "---:|" * (len(algorithms) + 1),
    ]
    for n, a in sorted({(r["n"], r["heterogeneity"]) for r in summary}):
        parts = []
        for alg in algorithms:
            r = cell.get((n, a, alg))
            parts.append(
                "—"
                if r is None
                else f"{_fmt(r['mean_paper_q'], 3)} / "
                f"{_fmt(r['mean_q'], 3)} / {_fmt(r['mean_time_s'], 3)}"
            )
        cm = cell[(n, a, algorithms[0])]["mean_cost_matrix_s"]
        lines.append(f"| {n} | {a} | " + " | ".join(parts) + f" | {_fmt(cm, 2)} |")
    return lines


def side_by_side(
    summary: Sequence[dict[str, Any]],
    key: str,
    reference: dict[tuple[int, str, int], float],
    digits: int,
    ref_digits: int,
) -> list[str]:
    """A paper-shaped table (rows n and algorithm, columns |A|) with ``ours (paper, ratio)``
    in every cell, for the paper's three algorithms."""
    cell = {(r["n"], r["algorithm"], r["heterogeneity"]): r[key] for r in summary}
    hets = sorted({r["heterogeneity"] for r in summary})
    lines = [
        "| I | algorithm | " + " | ".join(f"\\|A\\| = {a}" for a in hets) + " |",
        "|:---|:---|" + "---:|" * len(hets),
    ]
    for n in sorted({r["n"] for r in summary}):
        for alg in ("ga", "greedy", "dtaa"):
            if (n, alg, hets[0]) not in cell:
                continue
            parts = []
            for a in hets:
                ours, ref = cell.get((n, alg, a), math.nan), reference.get((n, alg, a))
                theirs = "" if ref is None else f" ({_fmt(ref, ref_digits)}, ×{_ratio(ours, ref)})"
                parts.append(_fmt(ours, digits) + theirs)
            lines.append(f"| n{n} m10 | {LABELS[alg]} | " + " | ".join(parts) + " |")
    return lines


def paper_tables(summary: Sequence[dict[str, Any]], meta: dict[str, Any]) -> str:
    """Markdown: our means, our Table 1 and Table 2 next to the paper's, with ratios."""
    rows = sorted(
        summary,
        key=lambda r: (
            r["n"],
            list(LABELS).index(r["algorithm"]) if r["algorithm"] in LABELS else 99,
            r["heterogeneity"],
        ),
    )
    m = meta["machine"]
    s = meta["settings"]
    lines = [
        "# Section 7 rerun: ours next to the paper",
        "",
        f"Scenarios per cell: {s['scenarios']}; seed {s['seed']}; cell {s['cell_size']} m, "
        f"stencil {s['stencil']}; communication range {s['communication_range']} "
        f"(None = fully connected); options {json.dumps(meta['options'])}.",
        f"Ours: {m['processor']} ({m['cpus']} CPUs), {m['platform']}, Python {m['python']}, "
        f"--jobs {s['jobs']}; study wall time {meta['wall_s']:.0f} s. "
        f"Paper: {PAPER_MACHINE}.",
        "",
        "q = objective / certified lower bound (never below 1); paper q = objective / the "
        "paper's extended-Prim bound f^a (eq. 16, Theorem 1), which is not a valid lower "
        "bound for asymmetric costs and can make paper q fall below 1.",
        "",
        "## Summary: mean paper q / mean certified q / mean time (s)",
        "",
        *summary_table(summary),
        "",
        "## Paper-shaped tables: ours (paper, ×ratio ours/paper)",
        "",
        "Table 1, variance of paper q:",
        "",
        *side_by_side(summary, "var_paper_q", PAPER_VAR_Q, 4, 4),
        "",
        "Table 2, mean assignment time (s):",
        "",
        *side_by_side(summary, "mean_time_s", PAPER_TIME_S, 3, 2),
        "",
        "## Mean q",
        "",
        "| n | algorithm | \\|A\\| | mean paper q | mean q (certified) | scenarios | paper q < 1 |",
        "|---:|:---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['n']} | {r['algorithm']} | {r['heterogeneity']} | "
            f"{_fmt(r['mean_paper_q'], 3)} | {_fmt(r['mean_q'], 3)} | {r['scenarios']} | "
            f"{r.get('paper_q_below_1', '—')} |"
        )
    lines += [
        "",
        "## Table 1: variance of q",
        "",
        "| n | algorithm | \\|A\\| | var paper q (ours) | paper Table 1 | ratio ours/paper "
        "| var q certified (ours) |",
        "|---:|:---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ref = PAPER_VAR_Q.get((r["n"], r["algorithm"], r["heterogeneity"]))
        lines.append(
            f"| {r['n']} | {r['algorithm']} | {r['heterogeneity']} | "
            f"{_fmt(r['var_paper_q'], 4)} | {_fmt(ref, 4) if ref is not None else '—'} | "
            f"{_ratio(r['var_paper_q'], ref)} | {_fmt(r['var_q'], 4)} |"
        )
    lines += [
        "",
        "## Table 2: mean computation time (s)",
        "",
        "Assignment only, as in the paper; the cost matrix (planned once per scenario and "
        "shared by all algorithms) is timed apart.",
        "",
        "| n | algorithm | \\|A\\| | time ours (s) | paper Table 2 (s) | ratio ours/paper "
        "| cost matrix (s) |",
        "|---:|:---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ref = PAPER_TIME_S.get((r["n"], r["algorithm"], r["heterogeneity"]))
        lines.append(
            f"| {r['n']} | {r['algorithm']} | {r['heterogeneity']} | "
            f"{_fmt(r['mean_time_s'], 4)} | {_fmt(ref, 2) if ref is not None else '—'} | "
            f"{_ratio(r['mean_time_s'], ref)} | {_fmt(r['mean_cost_matrix_s'], 3)} |"
        )
    return "\n".join(lines) + "\n"


def _series(
    summary: Sequence[dict[str, Any]], n: int, algorithm: str, key: str
) -> tuple[list[int], list[float]]:
    pts = sorted(
        (r["heterogeneity"], r[key])
        for r in summary
        if r["n"] == n and r["algorithm"] == algorithm and not _missing(r[key])
    )
    return [p[0] for p in pts], [p[1] for p in pts]


def _algorithms(summary: Sequence[dict[str, Any]]) -> list[str]:
    seen = list(dict.fromkeys(r["algorithm"] for r in summary))
    return sorted(seen, key=lambda a: list(LABELS).index(a) if a in LABELS else 99)


def plot_q(path: Path, summary: Sequence[dict[str, Any]], n: int) -> Path:
    """Figs 6-8: mean q against |A|, one colour per algorithm; solid the paper's q, dashed
    the certified q."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for algorithm in _algorithms(summary):
        colour = COLOURS.get(algorithm)
        x, y = _series(summary, n, algorithm, "mean_paper_q")
        if x:
            ax.plot(x, y, "o-", color=colour, label=f"{LABELS.get(algorithm, algorithm)}")
        x, y = _series(summary, n, algorithm, "mean_q")
        if x:
            ax.plot(x, y, "s--", color=colour, alpha=0.7, markersize=4)
    ax.axhline(1.0, color="grey", linewidth=0.8)
    ax.plot([], [], "k-", label="paper q (f / f^a)")
    ax.plot([], [], "k--", label="certified q")
    ax.set_xlabel("heterogeneity |A|")
    ax.set_ylabel("mean q")
    ax.set_title(f"n{n} m10: mean solution quality")
    ax.set_xticks(sorted({r["heterogeneity"] for r in summary}))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_times(path: Path, summary: Sequence[dict[str, Any]]) -> Path:
    """Mean assignment time against |A|, one panel per n (log scale); dotted the paper's
    Table 2, grey the cost-matrix time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sizes = sorted({r["n"] for r in summary})
    fig, axes = plt.subplots(
        1, len(sizes), figsize=(4.5 * len(sizes), 4), squeeze=False, sharey=True
    )
    for ax, n in zip(axes[0], sizes, strict=True):
        for algorithm in _algorithms(summary):
            colour = COLOURS.get(algorithm)
            x, y = _series(summary, n, algorithm, "mean_time_s")
            if x:
                ax.plot(x, y, "o-", color=colour, label=LABELS.get(algorithm, algorithm))
            ref = sorted(
                (a, t) for (m, alg, a), t in PAPER_TIME_S.items() if m == n and alg == algorithm
            )
            if ref:
                ax.plot([p[0] for p in ref], [p[1] for p in ref], ":", color=colour, alpha=0.7)
        x, y = _series(summary, n, _algorithms(summary)[0], "mean_cost_matrix_s")
        ax.plot(x, y, "x-", color="grey", label="cost matrix")
        ax.plot([], [], "k:", label="paper Table 2")
        ax.set_yscale("log")
        ax.set_xticks(sorted({r["heterogeneity"] for r in summary}))
        ax.set_title(f"n{n} m10")
        ax.set_xlabel("heterogeneity |A|")
        ax.grid(alpha=0.3, which="both")
    axes[0][0].set_ylabel("mean time per scenario (s)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_all(
    out: Path,
    rows: Sequence[dict[str, Any]],
    summary: Sequence[dict[str, Any]],
    meta: dict[str, Any],
) -> list[Path]:
    """Write every output of the study into ``out``; the paths written."""

    written = [
        write_csv(out / "runs.csv", rows, RUN_COLUMNS),
        write_csv(out / "summary.csv", summary, SUMMARY_COLUMNS),
        write_json(out / "summary.json", summary, meta),
    ]
    tables = out / "paper_tables.md"
    tables.write_text(paper_tables(summary, meta))
    written.append(tables)
    for n in sorted({r["n"] for r in summary}):
        written.append(plot_q(out / f"q_n{n}.png", summary, n))
    written.append(plot_times(out / "times.png", summary))
    return written


def read_runs(path: Path) -> list[dict[str, Any]]:
    """``runs.csv`` back into rows with numbers (``n/a`` as NaN)."""

    ints = {"n", "heterogeneity", "index", "seed"}
    text = {"algorithm", "status"}
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return [
        {
            c: r[c]
            if c in text
            else int(r[c])
            if c in ints
            else math.nan
            if r[c] == "n/a"
            else float(r[c])
            for c in RUN_COLUMNS
        }
        for r in rows
    ]


def report(out: Path) -> list[Path]:
    """Rewrite every output of the study in ``out`` from its ``runs.csv``."""

    rows = read_runs(out / "runs.csv")
    meta = json.loads((out / "summary.json").read_text())["meta"]
    return write_all(out, rows, summarise(rows), meta)


if __name__ == "__main__":
    import sys

    for written in report(Path(sys.argv[1])):
        print(written)
