"""`pip install ./clients` alone: the SDK-only distribution solves against a real service.

Slow by nature (a fresh venv and a pip install, ~20 s with the wheel cache): marked slow, run
in CI.
"""

from __future__ import annotations

import json
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from tests.helpers.processes import ROOT, free_port, start_api

HEAVY = {"numpy", "scipy", "pyvrp", "fastapi", "starlette", "rq", "redis", "uvicorn", "matplotlib"}


@pytest.mark.slow
def test_sdk_only_install_is_light_and_solves_the_paper_scenario(tmp_path: Path) -> None:
    env_dir = tmp_path / "sdk"
    venv.create(env_dir, with_pip=True)
    python = str(env_dir / "bin" / "python")
    subprocess.run(
        [python, "-m", "pip", "install", "--quiet", str(ROOT / "clients")],
        check=True,
        capture_output=True,
        timeout=600,
    )
    listed = subprocess.run(
        [python, "-m", "pip", "list", "--format", "json"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    installed = {p["name"].lower() for p in json.loads(listed)}
    assert "driftfleet-client" in installed and "driftfleet" not in installed
    assert not installed & HEAVY, installed & HEAVY

    scenario = ROOT / "examples" / "paper.json"
    cli = subprocess.run(
        [sys.executable, "-m", "driftfleet", "solve", str(scenario), "--json", "-q"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    port = free_port()
    with start_api(port):
        code = (
            "import json, sys\n"
            "from driftfleet_client import DriftFleetClient\n"
            "with DriftFleetClient(sys.argv[1]) as client:\n"
            "    fc = client.solve(json.load(open(sys.argv[2])), progress=False)\n"
            "print(fc.summary.objective)\n"
        )
        sdk = subprocess.run(
            [python, "-c", code, f"http://127.0.0.1:{port}", str(scenario)],
            capture_output=True,
            text=True,
            timeout=120,
            cwd=tmp_path,
        )
    assert sdk.returncode == 0, sdk.stderr
    assert float(sdk.stdout) == json.loads(cli.stdout)["objective"]
