"""driftfleet.workers.assignment stays pure: importing it pulls in none of the service stack."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

FORBIDDEN = (
    "pydantic",
    "redis",
    "rq",
    "fastapi",
    "httpx",
    "driftfleet.schemas",
    "driftfleet.service",
)


def test_import_does_not_load_service_modules():
    code = (
        "import json, sys; import driftfleet.workers.assignment, "
        "driftfleet.workers.assignment.hgs; "
        f"print(json.dumps(sorted(m for m in {list(FORBIDDEN)!r} if m in sys.modules)))"
    )
    root = Path(__file__).resolve().parents[2]
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout) == []
