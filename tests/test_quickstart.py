"""The README's first command, run as written in a fresh venv on a copy of the repository."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.geojson_check import assert_valid_result
from tests.helpers.processes import ROOT


def readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", quick, flags=re.S)


def test_quick_start_has_exactly_two_commands() -> None:
    commands = readme_commands()
    assert len(commands) == 2
    assert "driftfleet solve examples/paper.json" in commands[0]
    assert commands[1] == "bash scripts/test.sh"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "bash scripts/test.sh" in ci


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    return [p for p in out.stdout.decode().split("\0") if p]


def copy_checkout(destination: Path) -> Path:
    """The tracked files as a fresh clone has them (the namespace links stay links)."""
    for name in tracked_files():
        source, target = ROOT / name, destination / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if source.is_symlink():
            target.symlink_to(os.readlink(source))
        elif source.is_file():
            shutil.copy2(source, target)
    return destination


@pytest.mark.slow
def test_first_command_in_a_fresh_venv_writes_valid_geojson(tmp_path: Path) -> None:
    python = shutil.which("python3")
    assert python is not None
    copy = copy_checkout(tmp_path / "repo")
    command = readme_commands()[0]
    r = subprocess.run(
        ["bash", "-c", command], cwd=copy, capture_output=True, text=True, timeout=900
    )
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "objective" in r.stdout
    scenario = json.loads((ROOT / "examples" / "paper.json").read_text())
    assert_valid_result(json.loads((copy / "routes.geojson").read_text()), scenario)

    # One namespace: nothing generic lands at the top of site-packages.
    site = subprocess.run(
        [
            str(copy / ".venv/bin/python"),
            "-c",
            "import sysconfig; print(sysconfig.get_paths()['purelib'])",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    top = {p.name for p in Path(site).iterdir()}
    assert {"driftfleet", "driftfleet_client"} <= top
    assert not top & {"schemas", "workers", "service", "clients", "benchmarks", "tests"}
    # driftfleet.solve() is what the CLI runs: the same objective, outside the checkout.
    cli = subprocess.run(
        [str(copy / ".venv/bin/driftfleet"), "solve", "examples/paper.json", "--json", "-q"],
        cwd=copy,
        capture_output=True,
        text=True,
        check=True,
    )
    code = (
        "import json, sys, driftfleet; fc = driftfleet.solve(json.load(open(sys.argv[1]))); "
        "print(fc.summary.objective)"
    )
    api = subprocess.run(
        [str(copy / ".venv/bin/python"), "-c", code, str(copy / "examples/paper.json")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
    )
    assert float(api.stdout) == json.loads(cli.stdout)["objective"]
