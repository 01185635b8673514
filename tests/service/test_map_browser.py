"""The map page in a real browser: headless Chromium (Debian's `chromium`; scripts/test.sh
installs it) loads the page from uvicorn on loopback, runs Leaflet and our script, and draws.

Screenshots must be real maps (many colours, every vehicle's route colour, a dataset
mission's land in its colour), the script must have finished (the DOM it leaves behind), the
Content-Security-Policy must have refused nothing, and the browser's network log must show no
request to any host but the test server. Interaction (zoom buttons, dragging, the wheel, the
time slider) is driven by a test script added to the very page the app serves, its hash added
to the app's own policy: the page is exercised under its real CSP.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import json
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest
from driftfleet.service.app import create_app
from driftfleet.service.routes.maps import map_page
from driftfleet.service.settings import Settings
from driftfleet.workers.outputs.map_layers import LAND_COLOUR, map_layers, vehicle_colour
from matplotlib import image
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, Response
from starlette.routing import Route

from tests.clients.servers import LiveServer
from tests.conftest import small_scenario
from tests.map_cases import (
    GULF_CURRENTS,
    dataset_case,
    dataset_scenario,
    geographic_case,
    tide_case,
)

BROWSER_TIMEOUT_S = 90
JOB_TIMEOUT_S = 120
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
    # Console messages (script errors, CSP refusals) on stderr.
    "--enable-logging=stderr",
    "--v=0",
    # Nothing but loopback resolves: the browser's own background traffic stays offline.
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
)
PAGE_SITE = "http://127.0.0.1"
MIN_COLOURS = 500
"""A blank or unscripted page (white, or a bare legend) has a few dozen colours at most."""
MIN_LAND_PIXELS = 20_000
"""The example's coast and island fill ~60,000 px of the 1400 x 1000 screenshot."""
REFUSALS = re.compile(r"Content Security Policy|Refused to|Uncaught", re.I)


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    pytest.fail("no Chromium: run scripts/test.sh (it installs chromium with apt-get)")


def wait_job(http: httpx.Client, body: dict[str, Any]) -> dict[str, Any]:
    job = http.post("/v1/jobs", json=body).json()
    deadline = time.monotonic() + JOB_TIMEOUT_S
    while (status := http.get(f"/v1/jobs/{job['id']}").json())["status"] not in (
        "succeeded",
        "failed",
    ) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert status["status"] == "succeeded", status
    return status


@pytest.fixture(scope="module")
def server() -> Iterator[LiveServer]:
    """The app on a live server (embedded executor)."""
    live = LiveServer(create_app(Settings(redis_url=None))).start()
    try:
        yield live
    finally:
        live.stop()


@pytest.fixture(scope="module")
def map_url(server: LiveServer) -> str:
    """The map of a finished local-metre job."""
    with httpx.Client(base_url=server.url, timeout=10) as http:
        status = wait_job(http, {"scenario": small_scenario()})
    return server.url + status["links"]["map"]


@pytest.fixture(scope="module")
def dataset_map_url(server: LiveServer) -> str:
    """The map of a finished dataset mission (lon/lat, land, a coastal jet): the NetCDF file
    uploaded to POST /v1/datasets, then a job naming it."""
    with httpx.Client(base_url=server.url, timeout=30) as http:
        upload = http.post(
            "/v1/datasets",
            content=GULF_CURRENTS.read_bytes(),
            headers={"Content-Type": "application/x-netcdf"},
        )
        assert upload.status_code == 201, upload.text
        scenario = dataset_scenario()
        assert scenario["field"]["id"] == upload.json()["id"]  # content-addressed
        status = wait_job(http, {"scenario": scenario})
    return server.url + status["links"]["map"]


def browse(url: str, tmp_path: Path, *action: str) -> subprocess.CompletedProcess[str]:
    """One run of a fresh headless Chromium (its own profile) with its network log."""
    profile = tmp_path / "profile"
    return subprocess.run(
        [
            chromium(),
            *FLAGS,
            f"--user-data-dir={profile}",
            f"--log-net-log={tmp_path / 'net.json'}",
            "--virtual-time-budget=10000",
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


def assert_loopback_only(urls: list[str], page: str) -> None:
    """The log saw the page load itself, and nothing from any other host (data: URLs, the
    inlined Leaflet's icons, are no requests)."""
    assert page in urls, urls
    hosts = {urlsplit(u).hostname for u in urls if not u.startswith("data:")}
    assert hosts == {"127.0.0.1"}, urls


def console_problems(run: subprocess.CompletedProcess[str]) -> list[str]:
    return [line for line in run.stderr.splitlines() if REFUSALS.search(line)]


def pixels_of(shot: Path) -> np.ndarray:
    return (image.imread(shot)[:, :, :3] * 255).round().astype(np.int16).reshape(-1, 3)


def near(flat: np.ndarray, colour: str, tolerance: int = 8) -> int:
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(flat - rgb).max(axis=1) <= tolerance).sum())


def test_map_page_draws_in_chromium(map_url: str, tmp_path: Path) -> None:
    shot = tmp_path / "map.png"
    run = browse(map_url, tmp_path, f"--screenshot={shot}")
    assert image.imread(shot).shape[:2] == (1000, 1400)
    flat = pixels_of(shot)
    assert len(np.unique(flat, axis=0)) > MIN_COLOURS
    for k in range(3):  # each vehicle's colour is on screen (its route and start square)
        assert near(flat, vehicle_colour(k)) > 50, vehicle_colour(k)
    assert not console_problems(run)
    assert_loopback_only(page_requests(tmp_path / "net.json"), map_url)


def test_map_script_runs_to_the_end(map_url: str, tmp_path: Path) -> None:
    run = browse(map_url, tmp_path, "--dump-dom")
    dom = run.stdout
    assert 'data-rendered="true"' in dom  # the last line of map.js ran: no CSP refusal
    assert dom.count('class="route') >= 2  # the routed vehicles' lines
    assert dom.count('class="vehicle-start"') == 3
    assert dom.count("leaflet-tooltip target-label") == 4
    assert "T2 A·B" in dom and "objective" in dom
    assert dom.count('class="current-arrow"') == 21 * 21  # the paper field, every node
    assert 'id="time"' in dom and 'id="current-frames"' not in dom  # a current fixed in time
    # A scale bar, in metres: a local result is drawn on L.CRS.Simple, one unit a metre.
    scale = re.search(r'leaflet-control-scale-line"[^>]*>([^<]+)<', dom)
    assert scale and re.fullmatch(r"\d+ k?m", scale.group(1)), scale
    assert not console_problems(run)
    assert_loopback_only(page_requests(tmp_path / "net.json"), map_url)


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
    assert dom.count('class="vehicle selected"') == 1


@pytest.mark.parametrize(
    "fragment", ["#vehicle=%E0%A4%A", "#vehicle=nobody", "#vehicle=", "#vehicle=__proto__"]
)
def test_a_malformed_vehicle_hash_selects_nothing_and_throws_nothing(
    map_url: str, tmp_path: Path, fragment: str
) -> None:
    run = browse(map_url + fragment, tmp_path, "--dump-dom")
    assert 'data-rendered="true"' in run.stdout
    assert "(no route selected)" in run.stdout
    assert not console_problems(run), console_problems(run)


def test_dataset_mission_map_shows_land_and_currents(dataset_map_url: str, tmp_path: Path) -> None:
    shot = tmp_path / "dataset.png"
    run = browse(dataset_map_url, tmp_path, f"--screenshot={shot}")
    flat = pixels_of(shot)
    assert near(flat, LAND_COLOUR, 3) > MIN_LAND_PIXELS
    assert len(np.unique(flat, axis=0)) > MIN_COLOURS
    assert not console_problems(run)
    assert_loopback_only(page_requests(tmp_path / "net.json"), dataset_map_url)
    shutil.copy(shot, Path(tmp_path.parent, "dataset-map.png"))  # for a look by hand

    dom = browse(dataset_map_url, tmp_path, "--dump-dom").stdout
    assert 'data-rendered="true"' in dom
    land = re.findall(r'<path class="land"[^>]*\bd="([^"]+)"', dom)
    assert len(land) >= 2 and all(d.count("L") >= 3 for d in land)  # coast and island
    assert dom.count('class="current-arrow"') > 100
    assert "not drawn" not in dom and "speed (m/s)" in dom
    assert "land (dataset)" in dom and "EPSG:4326 (lon/lat)" in dom
    assert "leaflet-control-scale-line" in dom
    assert dom.count('class="graticule"') >= 6  # round degrees, labelled at the edges
    assert re.search(r'class="grid-label x"[^>]*>4\.\d+°<', dom)
    assert 'id="time"' in dom  # routes carry per-waypoint ETAs: the slider is there
    assert "<img" not in dom  # no basemap by default: not a single tile


FRAMES = "window.requestAnimationFrame = function (f) { return setTimeout(f, 16, 0); };"
"""Animation frames on a timer: headless Chromium dumping the DOM draws only a handful of
frames, and Leaflet moves and zooms the map in frames."""


def driven(page: str, policy: str, driver: str) -> tuple[str, str]:
    """``page`` with a test ``driver`` script run after it (and `FRAMES` before everything),
    and ``policy`` admitting both."""
    for script in (driver, FRAMES):
        digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
        policy = policy.replace("script-src ", f"script-src 'sha256-{digest}' ", 1)
    page = page.replace("</body>", f"<script>{driver}</script></body>")
    page = page.replace("<title>", f"<script>{FRAMES}</script><title>", 1)
    return page, policy


def serve_pages(pages: dict[str, tuple[str, str]]) -> LiveServer:
    """A server answering /map with ``pages["/map"]`` (page, Content-Security-Policy), read at
    each request, and tiles (any PNG) under /tiles/."""

    async def page(request: Request) -> Response:
        html, policy = pages[request.url.path]
        return HTMLResponse(html, headers={"Content-Security-Policy": policy})

    async def tile(request: Request) -> Response:
        png = Path(__file__).parents[2] / "service/static/vendor/leaflet/images/layers.png"
        return Response(png.read_bytes(), media_type="image/png")

    routes = [Route("/map", page), Route("/tiles/{z}/{x}/{y}.png", tile)]
    return LiveServer(Starlette(routes=routes)).start()


PAN_ZOOM = """
(function () {
  var map = window.driftfleetMap, body = document.body, steps = [];
  function record(name) {
    var c = map.getCenter();
    var scale = document.querySelector(".leaflet-control-scale-line");
    body.setAttribute("data-" + name, JSON.stringify(
      {zoom: map.getZoom(), lat: c.lat, lng: c.lng,
       scale: scale ? scale.textContent + " " + scale.style.width : null}));
  }
  function mouse(type, target, x, y) {
    target.dispatchEvent(new MouseEvent(type, {bubbles: true, cancelable: true, clientX: x,
                                               clientY: y, button: 0, buttons: 1, view: window}));
  }
  steps.push(function () {
    record("start"); document.querySelector(".leaflet-control-zoom-in").click(); });
  steps.push(function () { record("zoomed"); var pane = map.getContainer();
    mouse("mousedown", pane, 400, 400); mouse("mousemove", pane, 430, 420);
    mouse("mousemove", pane, 500, 460); mouse("mouseup", pane, 500, 460); });
  steps.push(function () { record("dragged");
    map.getContainer().dispatchEvent(new WheelEvent("wheel", {bubbles: true, cancelable: true,
      clientX: 500, clientY: 500, deltaY: 400, deltaMode: 0})); });
  steps.push(function () { record("wheeled");
    var slider = document.getElementById("time");
    if (slider) { slider.value = slider.max; slider.dispatchEvent(new Event("input")); }
    body.setAttribute("data-time", document.getElementById("time-now").textContent);
    body.setAttribute("data-done", "true"); });
  steps.forEach(function (step, k) { setTimeout(step, 1000 * (k + 1)); });
})();
"""


def state(dom: str, name: str) -> dict[str, Any]:
    match = re.search(rf'data-{name}="([^"]+)"', dom)
    assert match, f"the driver recorded no {name}"
    found: dict[str, Any] = json.loads(match.group(1).replace("&quot;", '"'))
    return found


def test_pan_zoom_scale_and_time_work_under_the_pages_policy(tmp_path: Path) -> None:
    scenario, result, store = dataset_case()
    layers = map_layers(scenario, result, store)
    live = serve_pages({"/map": driven(*map_page(layers), PAN_ZOOM)})
    try:
        run = browse(live.url + "/map", tmp_path, "--dump-dom")
    finally:
        live.stop()
    dom = run.stdout
    assert 'data-done="true"' in dom and not console_problems(run), console_problems(run)
    start, zoomed = state(dom, "start"), state(dom, "zoomed")
    dragged, wheeled = state(dom, "dragged"), state(dom, "wheeled")
    assert zoomed["zoom"] == pytest.approx(start["zoom"] + 0.5)  # zoomDelta
    assert start["scale"] and zoomed["scale"] != start["scale"]  # the scale bar follows
    # Dragging 100 px right and 60 px down moves the view west and north.
    assert dragged["lng"] < zoomed["lng"] and dragged["lat"] > zoomed["lat"]
    assert dragged["zoom"] == zoomed["zoom"]
    assert wheeled["zoom"] < dragged["zoom"]  # the wheel (scrolled down) zooms out
    # The slider at its end: the vehicles' dots sit at their last waypoints.
    last = max(r["etas"][-1] for r in layers["routes"] if r.get("etas"))
    assert re.search(r'data-time="t = (\d+):(\d\d):(\d\d)"', dom)
    h, m, s = map(int, re.search(r'data-time="t = (\d+):(\d\d):(\d\d)"', dom).groups())
    assert abs(3600 * h + 60 * m + s - last) <= max(1, last / 1000)
    assert dom.count('class="vehicle-now"') == sum(1 for r in layers["routes"] if r.get("etas"))


SLIDE = """
(function () {
  var map = window.driftfleetMap, slider = document.getElementById("time"), seen = {};
  function look(t) {
    slider.value = String(t);
    slider.dispatchEvent(new Event("input"));
    var arrows = 0, east = 0, dots = {};
    map.eachLayer(function (layer) {
      var o = layer.options || {};
      if (o.className === "current-arrow") {
        var shaft = layer.getLatLngs()[0];
        arrows++; east += shaft[1].lng - shaft[0].lng;
      }
      if (o.className === "vehicle-now") {
        var p = layer.getLatLng(); dots[o.fillColor] = [p.lng, p.lat];
      }
    });
    seen[t] = {arrows: arrows, east: east, dots: dots,
               now: document.getElementById("time-now").textContent};
  }
  setTimeout(function () {
    [0, 150, 300, 450, 1000].forEach(look);
    document.body.setAttribute("data-seen", JSON.stringify(seen));
    document.body.setAttribute("data-done", "true");
  }, 300);
})();
"""
"""Moves the time slider through the tide (east, half, slack, half west, west) and records the
arrows on the map and every vehicle's dot at each time."""


def test_the_time_slider_moves_the_tide_and_the_vehicles(tmp_path: Path) -> None:
    from driftfleet.workers.outputs.map_time import position_at

    scenario, result = tide_case()
    layers = map_layers(scenario, result)
    live = serve_pages({"/map": driven(*map_page(layers), SLIDE)})
    try:
        run = browse(live.url + "/map", tmp_path, "--dump-dom")
    finally:
        live.stop()
    dom = run.stdout
    assert 'data-done="true"' in dom and not console_problems(run), console_problems(run)
    assert 'id="current-frames"' in dom and "4 frames from 0:00:00" in dom
    seen = state(dom, "seen")
    arrows = {int(t): (v["arrows"], v["east"]) for t, v in seen.items()}
    assert arrows[0][0] == arrows[150][0] == arrows[450][0] == arrows[1000][0] == 21 * 21
    assert arrows[300][0] == 0  # slack water: no arrow
    assert arrows[0][1] > 0 and arrows[150][1] == pytest.approx(arrows[0][1] / 2, rel=1e-3)
    assert arrows[450][1] == pytest.approx(-arrows[150][1], rel=1e-3)
    assert arrows[1000][1] == pytest.approx(-arrows[0][1], rel=1e-3)
    assert seen["450"]["now"] == "t = 0:07:30"
    moving = [r for r in layers["routes"] if r["track"] and len(r["coordinates"]) > 1]
    for t, v in seen.items():
        assert len(v["dots"]) == len(moving)
        for r in moving:
            expected = position_at(r["track"], r["coordinates"][0], float(t))
            assert v["dots"][r["colour"]] == pytest.approx(expected, abs=1e-6), (t, r["vehicle"])
    assert seen["0"]["dots"] != seen["450"]["dots"]


END = """
setTimeout(function () {
  var slider = document.getElementById("time");
  slider.value = slider.max;
  slider.dispatchEvent(new Event("input"));
  document.body.setAttribute("data-done", "true");
}, 200);
"""


def test_a_dataset_read_in_time_redraws_its_lon_lat_arrows(tmp_path: Path) -> None:
    scenario, result, store = dataset_case()
    varying = copy.deepcopy(scenario)
    varying["field"]["time"] = "varying"
    varying["start_time"] = "2024-06-01T12:00:00Z"
    layers = map_layers(varying, result, store)
    assert len(layers["field"]["frames"]) == 3
    live = serve_pages({"/map": driven(*map_page(layers), END)})
    try:
        run = browse(live.url + "/map", tmp_path, "--dump-dom")
    finally:
        live.stop()
    dom = run.stdout
    assert 'data-done="true"' in dom and not console_problems(run), console_problems(run)
    assert "3 frames from 0:00:00" in dom and "EPSG:4326 (lon/lat)" in dom
    assert dom.count('class="current-arrow"') > 100  # the last frame's, on the water
    assert len(re.findall(r'<path class="land"', dom)) >= 2


def test_a_basemap_setting_draws_tiles_from_that_host_only(tmp_path: Path) -> None:
    scenario, result, store = dataset_case()
    layers = map_layers(scenario, result, store)
    pages: dict[str, tuple[str, str]] = {}
    live = serve_pages(pages)
    try:
        settings = Settings(
            redis_url=None,
            map_tile_url=live.url + "/tiles/{z}/{x}/{y}.png",
            map_tile_attribution="© test tiles <b>",
        )
        from driftfleet.service.routes.maps import basemap

        page, policy = map_page(layers, basemap(settings))
        assert f"img-src data: {live.url};" in policy
        pages["/map"] = (page, policy)
        run = browse(live.url + "/map", tmp_path, "--dump-dom")
    finally:
        live.stop()
    dom = run.stdout
    assert 'data-rendered="true"' in dom and not console_problems(run)
    assert dom.count('class="leaflet-tile') >= 4 and "© test tiles &lt;b&gt;" in dom
    urls = page_requests(tmp_path / "net.json")
    assert sum("/tiles/" in u for u in urls) >= 4, urls
    assert {urlsplit(u).hostname for u in urls if not u.startswith("data:")} == {"127.0.0.1"}


def test_geographic_map_draws_in_lon_lat(tmp_path: Path) -> None:
    # A geographic job's page is the same function of its layers: render those from a file.
    page = tmp_path / "geo.html"
    page.write_text(map_page(map_layers(*geographic_case()))[0])
    run = browse(page.as_uri(), tmp_path, "--dump-dom")
    dom = run.stdout
    assert 'data-rendered="true"' in dom and not console_problems(run)
    assert "EPSG:4326 (lon/lat)" in dom and "leaflet-control-scale-line" in dom
    obstacles = re.findall(r'<path class="obstacle"[^>]*\bd="([^"]+)"', dom)
    assert len(obstacles) == 1 and obstacles[0].count("M") == 2  # the obstacle, with its hole
    assert dom.count('class="current-arrow"') > 100  # the uniform current


def test_a_cost_matrix_map_renders_on_metres_and_says_why_no_current(tmp_path: Path) -> None:
    # Caller-given travel times: no field, no region; positions span 10 m on L.CRS.Simple.
    import driftfleet
    from tests.conftest import matrix_scenario

    scenario = matrix_scenario()
    result = driftfleet.solve(scenario, algorithm="exact").model_dump(mode="json")
    page = tmp_path / "matrix.html"
    page.write_text(map_page(map_layers(scenario, result))[0])
    run = browse(page.as_uri(), tmp_path, "--dump-dom")
    dom = run.stdout
    assert 'data-rendered="true"' in dom and not console_problems(run)
    assert "travel times were given by the caller" in dom and 'class="current-arrow"' not in dom
    scale = re.search(r'leaflet-control-scale-line"[^>]*>([^<]+)<', dom)
    assert scale and re.fullmatch(r"\d+ m", scale.group(1)), scale  # metres, not kilometres
