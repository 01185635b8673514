"""The README's first command, run as written in a fresh venv on a copy of the repository."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.geojson_check import assert_valid_result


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


@pytest.mark.slow
def test_first_command_in_a_fresh_venv_writes_valid_geojson(tmp_path: Path) -> None:
    python = shutil.which("python3")
    assert python is not None
    copy = tmp_path / "repo"
    for name in tracked_files():
        target = copy / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if (ROOT / name).is_file():
            shutil.copy2(ROOT / name, target)
    command = readme_commands()[0]
    r = subprocess.run(["bash", "-c", command], cwd=copy, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "objective" in r.stdout
    scenario = json.loads((ROOT / "examples" / "paper.json").read_text())
    assert_valid_result(json.loads((copy / "routes.geojson").read_text()), scenario)
