"""/docs and /redoc in a real browser load nothing from another host (ships are often offline).

Headless Chromium (Debian package ``chromium``; scripts/test.sh installs it) renders each page
with a fresh profile and writes a NetLog. Every request the page initiates must go to the app;
Chromium's own background traffic (component updates, accounts...) has no page initiator and
is not the page's doing. The rendered DOM proves the page's script ran and drew the API.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings

from tests.clients.servers import LiveServer

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-features=AutofillServerCommunication",
    "--virtual-time-budget=15000",
]

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")


@pytest.fixture(scope="module")
def server() -> Iterator[LiveServer]:
    live = LiveServer(create_app(Settings(redis_url=None))).start()
    yield live
    live.stop()


def page_requests(url: str, workdir: Path) -> tuple[list[str], str]:
    """Load ``url``: (every URL the page itself requested, the rendered DOM)."""
    assert CHROMIUM is not None
    netlog = workdir / "net.json"
    run = subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={workdir / 'profile'}",
            f"--log-net-log={netlog}",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    log = json.loads(netlog.read_text())
    kinds = {number: name for name, number in log["constants"]["logEventTypes"].items()}
    origin = url.split("/", 3)[:3]
    page = [
        event["params"]["url"]
        for event in log["events"]
        if kinds[event["type"]] == "URL_REQUEST_START_JOB"
        and event.get("params", {}).get("initiator") == "/".join(origin)
    ]
    return page, run.stdout


@pytest.mark.parametrize(
    ("path", "drawn"), [("/docs", "submit_job"), ("/redoc", "Submit a scenario to plan and assign")]
)
def test_docs_page_loads_nothing_from_other_hosts(
    server: LiveServer, tmp_path: Path, path: str, drawn: str
) -> None:
    page, dom = page_requests(server.url + path, tmp_path)
    assert f"{server.url}/openapi.json" in page, page  # the page's script ran
    assert drawn in dom  # and drew the operations
    outside = [u for u in page if not u.startswith(server.url + "/")]
    assert outside == [], outside
