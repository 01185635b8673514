"""The CLI's dataset commands against a real `driftfleet serve`: upload prints the id, submit
--currents plans with the uploaded file at the chosen slice, and the server's address comes
from DRIFTFLEET_BASE_URL when --url is not given."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.helpers.processes import ROOT, free_port, start_api

SCENARIO = str(ROOT / "examples" / "gulf.json")
CURRENTS = str(ROOT / "examples" / "gulf_currents.nc")


def run(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    environment = {k: v for k, v in os.environ.items() if not k.startswith("DRIFTFLEET_")}
    environment.update(env)
    return subprocess.run(
        [sys.executable, "-m", "driftfleet", *args],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=300,
        env=environment,
    )


@pytest.fixture(scope="module")
def url() -> Iterator[str]:
    port = free_port()
    with start_api(port):
        yield f"http://127.0.0.1:{port}"


def test_upload_prints_the_id_and_show_reads_it_back(url: str) -> None:
    r = run("datasets", "upload", CURRENTS, "--url", url)
    assert r.returncode == 0, r.stderr
    dataset_id = r.stdout.strip()
    assert len(dataset_id) == 64 and int(dataset_id, 16) >= 0
    assert "uo/vo" in r.stderr and "2 times" in r.stderr
    # No --url: DRIFTFLEET_BASE_URL says where the service is.
    shown = run("datasets", "show", dataset_id, DRIFTFLEET_BASE_URL=url)
    assert shown.returncode == 0, shown.stderr
    assert json.loads(shown.stdout)["id"] == dataset_id
    missing = run("datasets", "show", "0" * 64, DRIFTFLEET_BASE_URL=url)
    assert missing.returncode == 3 and "dataset_not_found" in missing.stderr


def test_submit_with_currents_records_the_slice(url: str, tmp_path: Path) -> None:
    out = tmp_path / "gulf.geojson"
    r = run(
        "submit",
        SCENARIO,
        "--currents",
        CURRENTS,
        "--time",
        "2024-06-02T00:00:00Z",
        "--depth",
        "0",
        "--out",
        str(out),
        "-q",
        DRIFTFLEET_BASE_URL=url,
    )
    assert r.returncode == 0, r.stderr
    # The table: times as h:mm:ss and the slice used.
    assert "currents           dataset" in r.stdout and "2024-06-02T00:00:00Z" in r.stdout
    assert ":" in r.stdout.split("objective", 1)[1].split()[0]
    fc = json.loads(out.read_text())
    dataset = fc["summary"]["dataset"]
    assert dataset["time"] == "2024-06-02T00:00:00Z" and dataset["requested_time"].startswith(
        "2024-06-02"
    )
    assert dataset["depth"] == pytest.approx(0.494025)
    assert any(f["properties"]["role"] == "obstacle" for f in fc["features"])
    # A WGS 84 result: no warning about local metres.
    assert "WGS 84" not in r.stderr


def test_submit_with_a_time_far_outside_the_file_fails_naming_it(url: str) -> None:
    r = run(
        "submit",
        SCENARIO,
        "--currents",
        CURRENTS,
        "--time",
        "2030-01-01T00:00:00Z",
        "-q",
        "--url",
        url,
    )
    assert r.returncode == 3
    assert "scenario.field.time" in r.stderr or "field.time" in r.stderr
    assert "outside the dataset's times" in r.stderr


def test_a_bad_file_is_refused_saying_what_was_looked_for(url: str, tmp_path: Path) -> None:
    bad = tmp_path / "bad.nc"
    bad.write_bytes(b"not netcdf")
    r = run("datasets", "upload", str(bad), "--url", url)
    assert r.returncode == 3 and "not a readable NetCDF file" in r.stderr
