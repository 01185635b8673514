"""`driftfleet solve --currents ... --format ...` as a newcomer runs docs/scenario.md's command."""

from __future__ import annotations

import json
from pathlib import Path

import gpxpy

from tests.export_checks import assert_valid_gpx, assert_valid_qgc_plan
from tests.geo.helpers import ROOT, example
from tests.test_cli import cli

SCENARIO = str(ROOT / "examples" / "gulf.json")
CURRENTS = str(ROOT / "examples" / "gulf_currents.nc")


def test_committed_example_is_what_the_script_writes() -> None:
    assert json.loads(Path(SCENARIO).read_text()) == json.loads(json.dumps(example().SCENARIO))
    assert Path(CURRENTS).stat().st_size < 200_000


def test_readme_command_geojson_gpx_and_qgc(tmp_path: Path) -> None:
    out = tmp_path / "gulf.geojson"
    r = cli("solve", SCENARIO, "--currents", CURRENTS, "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    fc = json.loads(out.read_text())
    assert fc["summary"]["crs"] == "EPSG:4326"
    gpx = tmp_path / "gulf.gpx"
    r = cli(
        "solve",
        SCENARIO,
        "--currents",
        CURRENTS,
        "--time",
        "2024-06-02T00:00:00Z",
        "--depth",
        "0",
        "--format",
        "gpx",
        "--out",
        str(gpx),
        "-q",
    )
    assert r.returncode == 0, r.stderr
    assert gpxpy.parse(gpx.read_text()).routes
    assert_valid_gpx(gpx.read_text())
    plans = tmp_path / "plans"
    r = cli(
        "solve",
        SCENARIO,
        "--currents",
        CURRENTS,
        "--format",
        "qgc",
        "--firmware",
        "px4",
        "--out",
        str(plans),
        "-q",
        "--json",
    )
    assert r.returncode == 0, r.stderr
    routed = [v for v, targets in json.loads(r.stdout)["routes"].items() if targets]
    assert sorted(p.stem for p in plans.glob("*.plan")) == sorted(routed)
    plan = json.loads((plans / f"{routed[0]}.plan").read_text())
    assert_valid_qgc_plan(plan)
    assert plan["mission"]["firmwareType"] == 12


def test_without_currents_the_placeholder_dataset_is_named(tmp_path: Path) -> None:
    r = cli("solve", SCENARIO, "-q")
    assert r.returncode == 2
    assert "scenario.field.id" in r.stderr and "no dataset" in r.stderr


def test_gpx_of_a_local_scenario_says_why(tmp_path: Path) -> None:
    r = cli(
        "solve",
        str(ROOT / "examples" / "paper.json"),
        "--format",
        "gpx",
        "--out",
        str(tmp_path / "x.gpx"),
        "-q",
    )
    assert r.returncode == 2 and "local metres" in r.stderr


def test_bad_currents_file_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"nope")
    r = cli("solve", SCENARIO, "--currents", str(bad), "-q")
    assert r.returncode == 2 and "--currents" in r.stderr and "NetCDF" in r.stderr
