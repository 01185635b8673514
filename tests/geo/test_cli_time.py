"""``--time varying`` on every command that takes ``--currents`` (DESIGN 2c): the file's
currents in time from the scenario's start_time on; the summary table shows the steps read
and the warnings."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from driftfleet.workers.geo import datasets

import driftfleet
from driftfleet.cli import build_parser, summary_table, with_dataset
from tests.helpers.processes import ROOT
from tests.helpers.scenarios import small_scenario

SCENARIO = ROOT / "examples" / "gulf.json"
CURRENTS = ROOT / "examples" / "gulf_currents.nc"


@pytest.mark.parametrize(
    "command",
    [
        ["solve", "s.json"],
        ["plot", "s.json", "--out", "x.png"],
        ["submit", "s.json"],
    ],
    ids=lambda c: c[0],
)
def test_every_command_with_currents_takes_time_varying(command: list[str]) -> None:
    args = build_parser().parse_args([*command, "--currents", "c.nc", "--time", "varying"])
    assert args.currents == "c.nc" and args.time == "varying"


def test_the_help_says_what_varying_reads() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "driftfleet", "solve", "--help"],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=120,
    )
    assert "'varying'" in " ".join(r.stdout.split()) and "start_time" in r.stdout


def test_varying_reaches_the_dataset_field() -> None:
    scenario = json.loads(SCENARIO.read_text())
    local, _ = datasets.with_currents(scenario, CURRENTS.read_bytes(), "varying")
    assert local["field"]["time"] == "varying"
    remote = with_dataset(scenario, "a" * 64, "varying", None)
    assert remote["field"] == {"kind": "dataset", "id": "a" * 64, "time": "varying"}


def test_varying_without_start_time_exits_2_naming_it() -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "driftfleet",
            "solve",
            str(SCENARIO),
            "--currents",
            str(CURRENTS),
            "--time",
            "varying",
            "-q",
        ],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=300,
    )
    assert r.returncode == 2, r.stderr
    assert "scenario.start_time" in r.stderr and "varying" in r.stderr


def test_the_table_shows_the_steps_read_and_the_warnings() -> None:
    fc = driftfleet.solve(small_scenario(), "greedy").model_dump(mode="json")
    fc["summary"]["dataset"] = {
        "id": "f" * 64,
        "time": "2024-06-01T06:00:00Z",
        "last_time": "2024-06-02T00:00:00Z",
        "depth": 0.494,
    }
    fc["summary"]["warnings"] = ["the mission outlasts the current: ..."]
    table = summary_table(fc)
    assert "time 2024-06-01T06:00:00Z to 2024-06-02T00:00:00Z" in table
    assert table.splitlines()[-1] == "warning: the mission outlasts the current: ..."
    assert "warning" not in summary_table(
        driftfleet.solve(small_scenario(), "greedy").model_dump(mode="json")
    )
