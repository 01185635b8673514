"""The Section 7 study in a tiny setting: files, columns, row counts and sane values."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from driftfleet.paper import study as paper
from driftfleet.paper import summary

ROOT = Path(__file__).resolve().parents[2]
SMALL = [
    "--scenarios",
    "1",
    "--sizes",
    "50",
    "--heterogeneity",
    "1,3",
    "--algorithms",
    "dtaa,greedy,ga,hgs,exact",
    "--ga-generations",
    "30",
    "--hgs-time-limit",
    "0.2",
    "--quiet",
]


def read_csv(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open() as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


@pytest.fixture(scope="module")
def small_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("paper")
    assert paper.main(["--out", str(out), *SMALL]) == 0
    return out


def test_writes_every_file(small_study: Path) -> None:
    for name in (
        "runs.csv",
        "summary.csv",
        "summary.json",
        "paper_tables.md",
        "q_n50.png",
        "times.png",
    ):
        assert (small_study / name).stat().st_size > 0, name
    assert (small_study / "q_n50.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_runs_csv(small_study: Path) -> None:
    columns, rows = read_csv(small_study / "runs.csv")
    assert columns == list(summary.RUN_COLUMNS)
    assert len(rows) == 2 * 5  # two heterogeneities, five algorithms, one scenario
    for row in rows:
        # exact included: the branch-and-cut proves these 50-target missions (issue 21).
        assert row["status"] == "ok"
        values = {c: float(row[c]) for c in summary.RUN_COLUMNS[4:11]}
        assert all(math.isfinite(v) for v in values.values()), row
        assert values["q"] >= 1 - 1e-9  # the certified bound never exceeds the optimum
        assert values["lower_bound"] <= values["objective"] + 1e-6
        assert values["time_s"] >= 0 and values["cost_matrix_s"] > 0
    # The proven optimum is no worse than any algorithm's plan of the same mission.
    for a in ("1", "3"):
        mine = {r["algorithm"]: float(r["objective"]) for r in rows if r["heterogeneity"] == a}
        assert all(mine["exact"] <= v * (1 + 1e-9) for v in mine.values()), mine


def test_summary_files(small_study: Path) -> None:
    columns, rows = read_csv(small_study / "summary.csv")
    assert columns == list(summary.SUMMARY_COLUMNS)
    assert {(r["heterogeneity"], r["algorithm"]) for r in rows} == {
        (a, alg) for a in ("1", "3") for alg in ("dtaa", "greedy", "ga", "hgs", "exact")
    }
    data = json.loads((small_study / "summary.json").read_text())
    assert data["meta"]["settings"]["scenarios"] == 1
    assert len(data["summary"]) == len(rows)
    for row in data["summary"]:
        assert set(row) == set(summary.SUMMARY_COLUMNS)
        assert row["scenarios"] == 1 and row["mean_q"] >= 1 - 1e-9
        assert all(math.isfinite(row[c]) for c in summary.SUMMARY_COLUMNS[3:9])
    tables = (small_study / "paper_tables.md").read_text()
    assert "Table 1" in tables and "Table 2" in tables and "37.04" in tables


def test_results_do_not_depend_on_jobs(tmp_path: Path) -> None:
    args = [
        "--scenarios",
        "2",
        "--sizes",
        "50",
        "--heterogeneity",
        "3",
        "--algorithms",
        "dtaa,greedy,ga",
        "--ga-generations",
        "10",
        "--quiet",
    ]
    paper.main(["--out", str(tmp_path / "one"), *args, "--jobs", "1"])
    paper.main(["--out", str(tmp_path / "two"), *args, "--jobs", "2"])

    def key_columns(folder: Path) -> list[tuple[str, ...]]:
        _, rows = read_csv(folder / "runs.csv")
        return [(r["index"], r["algorithm"], r["objective"], r["q"], r["seed"]) for r in rows]

    assert key_columns(tmp_path / "one") == key_columns(tmp_path / "two")


def test_cli_entry_point(tmp_path: Path) -> None:
    out = tmp_path / "cli"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "driftfleet",
            "bench",
            "paper",
            "--out",
            str(out),
            "--scenarios",
            "1",
            "--sizes",
            "50",
            "--heterogeneity",
            "1",
            "--algorithms",
            "dtaa,greedy",
            "--quiet",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    _, rows = read_csv(out / "runs.csv")
    assert [r["algorithm"] for r in rows] == ["dtaa", "greedy"]


def test_bad_choice_is_an_error(tmp_path: Path) -> None:
    assert paper.main(["--out", str(tmp_path), "--algorithms", "nope", "--quiet"]) == 2


def test_algorithm_seed_is_a_pure_function_of_the_key() -> None:
    assert paper.algorithm_seed(2019, 50, 3, 7) == paper.algorithm_seed(2019, 50, 3, 7)
    assert paper.algorithm_seed(2019, 50, 3, 7) != paper.algorithm_seed(2019, 50, 3, 8)


def test_report_rebuilds_from_runs(small_study: Path, tmp_path: Path) -> None:
    from driftfleet.paper import report as paper_report

    for name in ("runs.csv", "summary.json"):
        (tmp_path / name).write_bytes((small_study / name).read_bytes())
    paper_report.report(tmp_path)
    assert (tmp_path / "summary.csv").read_text() == (small_study / "summary.csv").read_text()
    assert (tmp_path / "times.png").exists()
