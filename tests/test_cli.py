"""The `driftfleet` command as a user runs it (subprocesses, real files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import httpx

from tests.geojson_check import assert_valid_result
from tests.helpers.processes import ROOT, free_port, start_api
from tests.helpers.scenarios import matrix_scenario, small_scenario


def cli(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "driftfleet", *args],
        cwd=ROOT,
        text=True,
        capture_output=True,
        input=stdin,
        timeout=300,
    )


def test_solve_prints_table_and_writes_geojson(tmp_path: Path) -> None:
    scenario = small_scenario()
    path = tmp_path / "s.json"
    path.write_text(json.dumps(scenario))
    out = tmp_path / "routes.geojson"
    r = cli("solve", str(path), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "objective" in r.stdout and "V1" in r.stdout and "q =" in r.stdout
    assert_valid_result(json.loads(out.read_text()), scenario)


def test_solve_json_prints_exactly_the_summary(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(matrix_scenario()))
    r = cli("solve", str(path), "--json", "--algorithm", "exact", "--seed", "4")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["algorithm"] == "exact" and summary["seed"] == 4
    assert summary["routes"] == {"V1": ["T1", "T2"]}
    assert set(summary) >= {
        "objective",
        "lower_bound",
        "q",
        "paper_lower_bound",
        "paper_q",
        "routes",
        "runtime_s",
    }


def test_solve_reads_stdin_and_options() -> None:
    r = cli(
        "solve",
        "-",
        "--json",
        "-a",
        "ga",
        "-o",
        "generations=5",
        "-o",
        "population=12",
        stdin=json.dumps(small_scenario()),
    )
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["algorithm"] == "ga"


def test_solve_bad_input_exits_2_naming_the_field(tmp_path: Path) -> None:
    scenario = small_scenario()
    scenario["vehicles"][1]["speed"] = -1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(scenario))
    r = cli("solve", str(path))
    assert r.returncode == 2
    assert "vehicles.1.speed" in r.stderr
    assert "Traceback" not in r.stderr


OBSTACLE_MESSAGE = "target 'T3' at [410, 400] is inside an obstacle"
"""How the CLI, the API's job errors and its 409s all word this (ids quoted, points as lists)."""


def test_solve_job_error_is_worded_as_the_api_words_it(tmp_path: Path) -> None:
    from driftfleet.service.app import create_app
    from driftfleet.service.settings import Settings
    from fastapi.testclient import TestClient

    from tests.conftest import wait_status

    scenario = small_scenario()
    scenario["targets"][2]["position"] = [410, 400]  # inside the obstacle [400,420]x[350,500]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(scenario))
    r = cli("solve", str(path))
    assert r.returncode == 2
    assert r.stderr.strip() == (
        f"error (planning_error) at scenario.targets.2.position: {OBSTACLE_MESSAGE}"
    )
    with TestClient(create_app(Settings(redis_url=None))) as client:
        job_id = client.post("/v1/jobs", json={"scenario": scenario}).json()["id"]
        assert wait_status(client, job_id)["error"]["message"] == OBSTACLE_MESSAGE
        result = client.get(f"/v1/jobs/{job_id}/result").json()
        assert result["message"] == OBSTACLE_MESSAGE
        assert result["path"] == ["scenario", "targets", 2, "position"]


def test_missing_file_is_a_clear_error() -> None:
    r = cli("solve", "/nonexistent/scenario.json")
    assert r.returncode == 2 and "No such file" in r.stderr and "Traceback" not in r.stderr


def test_worker_needs_redis_url() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "driftfleet", "worker", "--burst"],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)},
    )
    assert r.returncode == 2 and "REDIS_URL" in r.stderr


def test_serve_and_submit_through_the_sdk(tmp_path: Path) -> None:
    port = free_port()
    with start_api(port):
        path = tmp_path / "s.json"
        path.write_text(json.dumps(small_scenario()))
        out = tmp_path / "r.geojson"
        r = cli(
            "submit",
            str(path),
            "--url",
            f"http://127.0.0.1:{port}",
            "--json",
            "-q",
            "--out",
            str(out),
        )
        assert r.returncode == 0, r.stderr
        summary = json.loads(r.stdout)
        assert summary["algorithm"] == "dtaa" and summary["objective"] > 0
        assert_valid_result(json.loads(out.read_text()), small_scenario())

        url = f"http://127.0.0.1:{port}"
        done = json.loads(cli("jobs", "--url", url, "--json").stdout)["jobs"][0]
        assert done["status"] == "succeeded"
        long = httpx.post(
            f"{url}/v1/jobs",
            json={
                "scenario": small_scenario(),
                "algorithm": "ga",
                "options": {"generations": 10**6},
            },
        ).json()["id"]
        r = cli("cancel", long, "--url", url)
        assert r.returncode == 0 and r.stdout.split() == [long, "canceled"], r.stderr
        table = cli("jobs", "--url", url, "--limit", "1")
        assert table.returncode == 0
        assert long in table.stdout and "canceled" in table.stdout
        assert "older jobs: driftfleet jobs --cursor" in table.stdout
        r = cli("cancel", done["id"], "--url", url)
        assert r.returncode == 3
        assert f"already_finished: job '{done['id']}' already succeeded" in r.stderr


def test_times_print_as_h_mm_ss() -> None:
    from driftfleet.cli import hms

    assert [hms(x) for x in (0, 59.6, 3600, 4817.5, None, float("inf"))] == [
        "0:00:00",
        "0:01:00",
        "1:00:00",
        "1:20:18",
        "-",
        "-",
    ]


def test_a_local_geojson_warns_that_gis_tools_read_wgs84(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_scenario()))
    r = cli("solve", str(path), "--out", str(tmp_path / "routes.geojson"), "-q")
    assert r.returncode == 0, r.stderr
    assert "WGS 84" in r.stderr and '"origin"' in r.stderr
    placed = small_scenario(origin=[4.3, 43.2])
    path.write_text(json.dumps(placed))
    r = cli("solve", str(path), "--out", str(tmp_path / "placed.geojson"), "-q")
    assert r.returncode == 0 and "WGS 84" not in r.stderr


def test_server_commands_take_url_and_key_from_the_environment() -> None:
    for command in (["submit", "x.json"], ["jobs"], ["cancel", "j"], ["datasets", "upload", "f"]):
        r = cli(*command, "--help")
        assert "DRIFTFLEET_BASE_URL" in r.stdout and "DRIFTFLEET_API_KEY" in r.stdout
    for command in ("solve", "plot", "submit"):
        assert "--currents" in cli(command, "--help").stdout
