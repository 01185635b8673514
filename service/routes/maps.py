"""`GET /v1/jobs/{id}/map`: a self-contained HTML map of a finished job, on Leaflet.

The page carries its data (the layers of `workers.outputs.map_layers`), the vendored Leaflet
(`service/static/vendor/leaflet/`: leaflet.js, leaflet.css with its images as data: URLs) and
its own script and style (`service/static/map.js`, `map.css`), all inlined: by default
nothing is fetched from any host, not even this one, so it works offline and keeps working
when saved to a file. Its Content-Security-Policy allows exactly those inline scripts and
styles (by hash), data: images and nothing else, so a browser refuses any request the page
might try to make. With `DRIFTFLEET_MAP_TILE_URL` set, geographic maps draw that basemap and
the policy admits images from that tile server only.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from functools import lru_cache
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from driftfleet.service.errors import responses
from driftfleet.service.routes.jobs import find, require_succeeded
from driftfleet.service.security import Owner
from driftfleet.service.settings import Settings
from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

router = APIRouter(prefix="/jobs", tags=["jobs"])

VENDOR = ("vendor", "leaflet")
"""Where Leaflet is vendored, under service/static/."""


def _digest(text: str) -> str:
    return base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()


def _hashes(texts: tuple[str, ...]) -> str:
    return " ".join(f"'sha256-{_digest(x)}'" for x in texts)


def _inline_images(css: str, folder: Any) -> str:
    """Leaflet's stylesheet with its ``url(images/x.png)`` as data: URLs: a page saved to a
    file, or one whose policy allows no image host, still has its control icons."""

    def data_url(match: re.Match[str]) -> str:
        png = (folder / match.group(1)).read_bytes()
        return f"url(data:image/png;base64,{base64.b64encode(png).decode()})"

    return re.sub(r"url\((images/[\w.-]+\.png)\)", data_url, css)


@lru_cache(maxsize=1)
def _assets() -> tuple[tuple[str, str], tuple[str, str]]:
    """((Leaflet's script, our script), (Leaflet's style, our style)) of every map page."""
    static = resources.files("driftfleet.service") / "static"
    vendor = static.joinpath(*VENDOR)
    scripts = (
        (vendor / "leaflet.js").read_text(encoding="utf-8"),
        (static / "map.js").read_text(encoding="utf-8"),
    )
    styles = (
        _inline_images((vendor / "leaflet.css").read_text(encoding="utf-8"), vendor),
        (static / "map.css").read_text(encoding="utf-8"),
    )
    return scripts, styles


def tile_origin(url: str) -> str:
    """The CSP source of a tile URL template: its scheme and host, ``{s}`` subdomains as
    ``*``."""
    parts = urlsplit(url.replace("{s}", "subdomain"))
    host = (parts.hostname or "").replace("subdomain", "*")
    port = f":{parts.port}" if parts.port else ""
    return f"{parts.scheme}://{host}{port}"


def basemap(settings: Settings | None) -> dict[str, str] | None:
    """The basemap the settings name (tile URL template and attribution), or None."""
    if settings is None or not settings.map_tile_url:
        return None
    return {"url": settings.map_tile_url, "attribution": settings.map_tile_attribution}


def map_page(layers: dict[str, Any], tiles: dict[str, str] | None = None) -> tuple[str, str]:
    """The HTML of a map of ``layers`` and the Content-Security-Policy it needs.

    ``tiles`` (``{"url", "attribution"}``) adds a basemap under geographic maps; local-metre
    maps have no place on the Earth and never draw one.
    """
    scripts, styles = _assets()
    geographic = layers.get("crs") == "EPSG:4326"
    data = {**layers, "basemap": tiles if geographic else None}
    # JSON inside <script>: escape "<" so no value (a scenario name...) can close the tag.
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    title = html.escape(f"driftfleet map: {layers.get('name') or 'job'}")
    images = "data:" + (f" {tile_origin(tiles['url'])}" if tiles and geographic else "")
    policy = (
        "default-src 'none'; "
        f"script-src {_hashes(scripts)}; style-src {_hashes(styles)}; "
        f"img-src {images}; base-uri 'none'; form-action 'none'"
    )
    page = (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{title}</title>"
        + "".join(f"<style>{x}</style>" for x in styles)
        + '</head><body><div id="app"><div id="map" role="application" '
        'aria-label="map of the job"></div><aside id="legend"></aside></div>'
        f'<script type="application/json" id="map-data">{payload}</script>'
        + "".join(f"<script>{x}</script>" for x in scripts)
        + "</body></html>\n"
    )
    return page, policy


@router.get(
    "/{job_id}/map",
    response_class=HTMLResponse,
    operation_id="get_job_map",
    responses={
        200: {
            "content": {"text/html": {}},
            "description": "A self-contained HTML page on Leaflet (pan, zoom, scale bar; no "
            "external requests unless DRIFTFLEET_MAP_TILE_URL sets a basemap): the current "
            "field, obstacles and dataset land, every route with its direction and ETAs, "
            "targets with ids and demands (skipped ones marked), a time slider (the vehicles, "
            "and a current that changes in time, at the chosen time), and a legend "
            "with objective, bound and q",
        },
        # Errors are JSON (ErrorResponse), not the page's text/html.
        **{
            status: {
                "description": answer["description"],
                "content": {
                    "application/json": {"schema": {"$ref": "#/components/schemas/ErrorResponse"}}
                },
            }
            for status, answer in responses(
                401,
                404,
                409,
                503,
                descriptions={
                    409: "Job not finished, failed or canceled (code and job_status say which)"
                },
            ).items()
        },
    },
    summary="Map of the result (HTML)",
)
def job_map(request: Request, job_id: str, owner: Owner) -> HTMLResponse:
    from driftfleet.workers.outputs.map_layers import map_layers

    view = find(request, job_id, owner, with_result=True, with_request=True)
    result = require_succeeded(view)
    assert view.request is not None, "every backend keeps a job's request with its result"
    # The job's own dataset store: a dataset field's currents and land are drawn from the
    # slice the planner used.
    store = request.app.state.backend.datasets
    layers = map_layers(view.request["scenario"], result, store)
    page, policy = map_page(layers, basemap(request.app.state.settings))
    return HTMLResponse(
        page, headers={"Content-Security-Policy": policy, "X-Content-Type-Options": "nosniff"}
    )
