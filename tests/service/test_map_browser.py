"""The map page in a real browser: headless Chromium (Debian's `chromium`; scripts/test.sh
installs it) loads the page from uvicorn on loopback, runs its script and draws it.

The screenshot must be a real map (many colours, every vehicle's route colour present), the
script must have finished (the DOM it leaves behind), and the browser's network log must show
no request to any host but the test server.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from driftfleet.workers.outputs.map_layers import vehicle_colour
from matplotlib import image

from tests.clients.servers import LiveServer
from tests.conftest import small_scenario

BROWSER_TIMEOUT_S = 60
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-default-apps",
    "--disable-extensions",
    "--hide-scrollbars",
    "--window-size=1400,1000",
    # Nothing but loopback resolves: the browser's own background traffic stays offline.
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)
PAGE_SITE = "http://127.0.0.1"
MIN_COLOURS = 500
"""A blank or unscripted page (white, or a bare legend) has a few dozen colours at most."""


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    pytest.fail("no Chromium: run scripts/test.sh (it installs chromium with apt-get)")


@pytest.fixture(scope="module")
def map_url() -> Iterator[str]:
    """The map of a finished job on a live server (embedded executor)."""
    server = LiveServer(create_app(Settings(redis_url=None))).start()
    try:
        with httpx.Client(base_url=server.url, timeout=10) as http:
            job = http.post("/v1/jobs", json={"scenario": small_scenario()}).json()
            deadline = time.monotonic() + 60
            while (status := http.get(f"/v1/jobs/{job['id']}").json())["status"] not in (
                "succeeded",
                "failed",
            ) and time.monotonic() < deadline:
                time.sleep(0.05)
            assert status["status"] == "succeeded", status
        yield server.url + status["links"]["map"]
    finally:
        server.stop()


def browse(url: str, tmp_path: Path, *action: str) -> subprocess.CompletedProcess[str]:
    """One run of a fresh headless Chromium (its own profile) with its network log."""
    profile = tmp_path / "profile"
    return subprocess.run(
        [
            chromium(),
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--log-net-log={tmp_path / 'net.json'}",
            "--virtual-time-budget=5000",
            *action,
            url,
        ],
        capture_output=True,
        text=True,
        timeout=BROWSER_TIMEOUT_S,
        check=True,
        cwd=tmp_path,
    )


def page_requests(net_log: Path) -> list[str]:
    """The URL of every request the page caused, from Chromium's network log.

    A request belongs to the page when its initiator or its network isolation key (the top
    frame's site) is the page's site, http://127.0.0.1. Chromium's own background requests
    (network time, component updates, account checks, which the flags do not all silence)
    carry "not an origin" and a null or google.com key; they are not the page's doing, and
    the host-resolver rule keeps them off the network.
    """
    log = json.loads(net_log.read_text())
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params", {})
        if event["type"] != start or "url" not in params:
            continue
        if PAGE_SITE in (
            params.get("initiator", ""),
            *params.get("network_isolation_key", "").split(),
        ):
            urls.append(params["url"])
    return urls


def test_map_page_draws_in_chromium(map_url: str, tmp_path: Path) -> None:
    shot = tmp_path / "map.png"
    browse(map_url, tmp_path, f"--screenshot={shot}")
    pixels = (image.imread(shot)[:, :, :3] * 255).round().astype(np.int16)
    assert pixels.shape[:2] == (1000, 1400)
    flat = pixels.reshape(-1, 3)
    assert len(np.unique(flat, axis=0)) > MIN_COLOURS
    for k in range(3):  # each vehicle's colour is on screen (its route and start square)
        colour = np.array([int(vehicle_colour(k)[i : i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(flat - colour).max(axis=1) <= 8).sum() > 50, vehicle_colour(k)
    urls = page_requests(tmp_path / "net.json")
    assert any(u == map_url for u in urls), urls  # the log saw the page load itself
    assert {urlsplit(u).hostname for u in urls} == {"127.0.0.1"}, urls


def test_map_script_runs_to_the_end(map_url: str, tmp_path: Path) -> None:
    dom = browse(map_url, tmp_path, "--dump-dom").stdout
    assert 'data-rendered="true"' in dom  # the last line of map.js ran: no CSP refusal
    assert dom.count('class="route-group') == 3
    assert dom.count('class="target-label"') == 4
    assert "T2 A·B" in dom and "objective" in dom
    urls = page_requests(tmp_path / "net.json")
    assert urls and {urlsplit(u).hostname for u in urls} == {"127.0.0.1"}, urls


def test_selecting_a_route_shows_its_etas(map_url: str, tmp_path: Path) -> None:
    # Hover, click and a #vehicle= link all call the same select(); the link is scriptable.
    with httpx.Client() as http:
        page = http.get(map_url).text
    layers = json.loads(page.split('id="map-data">', 1)[1].split("</script>", 1)[0])
    route = max(layers["routes"], key=lambda r: len(r["stops"]))
    dom = browse(f"{map_url}#vehicle={route['vehicle']}", tmp_path, "--dump-dom").stdout
    etas = dom.split('id="etas"', 1)[1].split("</table>", 1)[0]
    assert f"{route['vehicle']} ({route['capability']}" in etas
    for stop in route["stops"]:
        assert f"<td>{stop['target']}</td>" in etas
        assert f"{round(stop['eta'])} s</td>" in etas
    assert 'class="route-group selected"' in dom


@pytest.mark.parametrize("fragment", ["%E0%A4%A", "__proto__", "constructor"])
def test_malformed_vehicle_hash_does_not_throw(map_url: str, tmp_path: Path, fragment: str) -> None:
    # A bad %-escape made decodeURIComponent throw before the page finished (issue 24).
    dom = browse(f"{map_url}#vehicle={fragment}", tmp_path, "--dump-dom").stdout
    assert 'data-rendered="true"' in dom
    assert 'class="route-group selected"' not in dom


def test_geographic_map_draws_on_lon_lat_axes(tmp_path: Path) -> None:
    # A geographic job cannot be submitted before the planner knows frames; its page is the
    # same function of its layers, so render those from a file.
    from driftfleet.service.routes.maps import map_page
    from driftfleet.workers.outputs.map_layers import map_layers

    from tests.map_cases import geographic_case

    page = tmp_path / "geo.html"
    page.write_text(map_page(map_layers(*geographic_case()))[0])
    dom = browse(page.as_uri(), tmp_path, "--dump-dom").stdout
    assert 'data-rendered="true"' in dom
    assert "longitude (°E)" in dom and "latitude (°N)" in dom
    assert ">10.105<" in dom and ">54.304<" in dom  # degree ticks, not metres
    assert dom.count('fill-rule="evenodd"') == 1  # the obstacle, with its hole
