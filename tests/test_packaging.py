"""The container files, as far as this machine allows (it has no Docker engine): the
Dockerfile's stages and sources, the entry point's dispatch, and the compose services."""

from __future__ import annotations

import os
import re
import stat
import subprocess
from pathlib import Path

from tests.helpers.processes import ROOT


def dockerfile() -> list[str]:
    return [
        line.strip()
        for line in (ROOT / "Dockerfile").read_text().splitlines()
        if line.strip() and not line.strip().startswith("#")
    ]


def test_dockerfile_is_multi_stage_non_root_and_copies_real_paths() -> None:
    lines = dockerfile()
    stages = [line for line in lines if line.startswith("FROM ")]
    assert len(stages) == 2 and "AS build" in stages[0] and "AS runtime" in stages[1]
    runtime = lines[lines.index(stages[1]) :]
    user = [line for line in runtime if line.startswith("USER ")]
    assert user and user[-1] != "USER root"
    for line in lines:
        if line.startswith("COPY ") and "--from=" not in line:
            sources = line.split()[1:-1]
            for source in sources:
                assert (ROOT / source).exists(), f"Dockerfile copies missing {source}"
    entry = next(line for line in lines if line.startswith("ENTRYPOINT"))
    assert "/usr/local/bin/entrypoint" in entry


def test_entrypoint_dispatches_api_worker_and_commands(tmp_path: Path) -> None:
    fake = tmp_path / "driftfleet"
    fake.write_text('#!/bin/sh\necho "driftfleet $*"\n')
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    script = ROOT / "scripts" / "docker-entrypoint.sh"
    env = {**os.environ, "PATH": f"{tmp_path}:{os.environ['PATH']}", "PORT": "9001"}

    def run(*args: str) -> str:
        return subprocess.run(
            ["sh", str(script), *args], env=env, capture_output=True, text=True, check=True
        ).stdout.strip()

    assert run() == "driftfleet serve --host 0.0.0.0 --port 9001"
    assert run("api", "--log-level", "debug") == (
        "driftfleet serve --host 0.0.0.0 --port 9001 --log-level debug"
    )
    assert run("worker", "--burst") == "driftfleet worker --burst"
    assert run("solve", "examples/paper.json") == "driftfleet solve examples/paper.json"


def test_compose_has_redis_api_and_worker_on_one_queue() -> None:
    text = (ROOT / "compose.yaml").read_text()
    for service in ("redis:", "api:", "worker:"):
        assert re.search(rf"^  {service}", text, flags=re.M), service
    assert "--appendonly" in text and "noeviction" in text
    assert text.count("REDIS_URL: redis://redis:6379/0") == 2
