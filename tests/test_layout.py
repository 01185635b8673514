"""The layout: no symbolic links, one import name per module, the SDK a dependency.

The clone and wheel tests build the checkout with pip (no network: ``--no-deps``, the build
backend from this venv) into a staging folder, a few seconds each.
"""

from __future__ import annotations

import email
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.helpers.processes import ROOT

PIP_BUILD = ("--quiet", "--no-deps", "--no-build-isolation", "--no-compile")


def _version(pyproject: Path) -> str:
    import tomllib

    return str(tomllib.loads(pyproject.read_text())["project"]["version"])


def test_the_repository_holds_no_symbolic_links() -> None:
    staged = subprocess.run(
        ["git", "ls-files", "-s"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.splitlines()
    links = [line.split("\t", 1)[1] for line in staged if line.startswith("120000 ")]
    assert links == []


def test_versions_agree() -> None:
    from driftfleet_client._version import __version__

    server, sdk = _version(ROOT / "pyproject.toml"), _version(ROOT / "clients" / "pyproject.toml")
    assert server == sdk == __version__
    import tomllib

    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert f"driftfleet-client=={sdk}" in deps


def test_every_package_folder_is_installed() -> None:
    """`packages` in pyproject.toml lists every folder with an __init__.py under the mapped
    folders, so no sub-package is silently left out of a wheel."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping: dict[str, str] = config["package-dir"]
    found = set()
    for name, folder in mapping.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            found.add(".".join([name, *rel.parts]) if rel.parts else name)
    assert found <= set(config["packages"]), found - set(config["packages"])


@pytest.mark.slow
def test_a_checkout_without_symlink_support_installs_and_solves(tmp_path: Path) -> None:
    clone = tmp_path / "clone"
    subprocess.run(
        ["git", "clone", "--quiet", "-c", "core.symlinks=false", str(ROOT), str(clone)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            *PIP_BUILD,
            "--target",
            str(site),
            "./clients",
            ".",
        ],
        cwd=clone,
        check=True,
        capture_output=True,
        timeout=300,
    )
    code = (
        "import json, sys, driftfleet\n"
        "from driftfleet.workers.errors import MissionError\n"
        "import driftfleet.workers.errors as errors\n"
        "assert errors.__file__.startswith(sys.argv[2]), errors.__file__\n"
        "fc = driftfleet.solve(json.load(open(sys.argv[1])), 'greedy')\n"
        "print(json.dumps({'objective': fc.summary.objective, 'routes': fc.summary.routes}))\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    out = subprocess.run(
        [sys.executable, "-c", code, str(clone / "examples" / "mission.json"), str(site)],
        cwd=tmp_path,  # not the checkout: nothing may come from its folders
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    got = json.loads(out.stdout)
    assert got["objective"] > 0 and any(got["routes"].values())


@pytest.mark.slow
def test_the_server_wheel_requires_the_sdk_and_ships_none_of_it(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", *PIP_BUILD[:3], "-w", str(tmp_path), "."],
        cwd=ROOT,
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("driftfleet-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        metadata = email.message_from_bytes(
            zf.read(next(n for n in names if n.endswith(".dist-info/METADATA")))
        )
    assert not [n for n in names if n.startswith("driftfleet_client")]
    shipped = (
        "schemas/scenario.py",
        "workers/mission.py",
        "service/app.py",
        "service/static/map.js",
    )
    for module in (f"driftfleet/{m}" for m in shipped):
        assert module in names, module
    requires = metadata.get_all("Requires-Dist") or []
    assert f"driftfleet-client=={_version(ROOT / 'clients' / 'pyproject.toml')}" in requires
    assert metadata["License-Expression"] == "MIT"
