"""`GET /v1/jobs/{id}/map`: a self-contained HTML map of a finished job.

The page carries its data (the layers of `workers.map_layers`) and its script and style
(`service/static/map.js`, `map.css`, inlined): nothing is fetched from any host, not even
this one, so it works offline and keeps working when saved to a file. Its Content-Security-
Policy allows exactly that inline script and style (by hash) and nothing else, so a browser
refuses any request the page might try to make.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
from functools import lru_cache
from importlib import resources
from typing import Any

from driftfleet.service.errors import responses
from driftfleet.service.routes.jobs import find, require_succeeded
from driftfleet.service.security import Owner
from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse

router = APIRouter(prefix="/jobs", tags=["jobs"])


@lru_cache(maxsize=1)
def _assets() -> tuple[str, str, str]:
    """(script, style, Content-Security-Policy) of every map page."""
    static = resources.files("driftfleet.service") / "static"
    script = (static / "map.js").read_text(encoding="utf-8")
    style = (static / "map.css").read_text(encoding="utf-8")

    def digest(text: str) -> str:
        return base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()

    policy = (
        f"default-src 'none'; script-src 'sha256-{digest(script)}'; "
        f"style-src 'sha256-{digest(style)}'; img-src data:; base-uri 'none'; "
        "form-action 'none'"
    )
    return script, style, policy


def map_page(layers: dict[str, Any]) -> tuple[str, str]:
    """The HTML of a map of ``layers`` and the Content-Security-Policy it needs."""
    script, style, policy = _assets()
    # JSON inside <script>: escape "<" so no value (a scenario name...) can close the tag.
    payload = json.dumps(layers, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")
    title = html.escape(f"driftfleet map: {layers.get('name') or 'job'}")
    page = (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{title}</title><style>{style}</style></head><body>"
        '<div id="app"><svg id="map" xmlns="http://www.w3.org/2000/svg" role="img" '
        'aria-label="map of the job"></svg><aside id="legend"></aside></div>'
        f'<script type="application/json" id="map-data">{payload}</script>'
        f"<script>{script}</script></body></html>\n"
    )
    return page, policy


@router.get(
    "/{job_id}/map",
    response_class=HTMLResponse,
    operation_id="get_job_map",
    responses={
        200: {
            "content": {"text/html": {}},
            "description": "A self-contained HTML page (no external requests): the current "
            "field, obstacles, every route with its direction and ETAs, targets with ids and "
            "demands, and a legend with objective, bound and q",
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
    page, policy = map_page(map_layers(view.request["scenario"], result))
    return HTMLResponse(
        page, headers={"Content-Security-Policy": policy, "X-Content-Type-Options": "nosniff"}
    )
