"""`driftfleet solve --objective` and mission constraints from the command line."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import small_scenario
from tests.test_cli import cli


def test_solve_objective_makespan(tmp_path: Path) -> None:
    scenario = small_scenario()
    scenario["targets"][0]["service_time"] = 60
    scenario["vehicles"][0]["end"] = [100, 100]
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scenario))
    r = cli("solve", str(path), "-a", "exact", "--objective", "makespan", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["objective_kind"] == "makespan"
    assert summary["objective"] == summary["makespan"] <= summary["total_time"]
    table = cli("solve", str(path), "-a", "exact", "--objective", "makespan")
    assert "makespan; total time" in table.stdout


def test_solve_ga_with_endurance_names_algorithm_and_constraint(tmp_path: Path) -> None:
    scenario = small_scenario()
    scenario["vehicles"][0]["endurance"] = 4000
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scenario))
    r = cli("solve", str(path), "-a", "ga")
    assert r.returncode == 2
    assert "at algorithm" in r.stderr and "ga does not support" in r.stderr
    assert "endurance" in r.stderr


def test_mission_example_solves_with_both_objectives() -> None:
    for objective in ("total_time", "makespan"):
        r = cli("solve", "examples/mission.json", "-a", "exact", "--objective", objective, "--json")
        assert r.returncode == 0, r.stderr
        summary = json.loads(r.stdout)
        assert summary["objective"] == summary[objective]
