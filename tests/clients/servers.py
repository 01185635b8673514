"""Real HTTP servers for the SDK tests: uvicorn on 127.0.0.1 in a background thread, and a
scripted app that answers each route with canned replies in turn.

No httpx mocking: the SDK talks to a socket, so retries, Retry-After and connection errors
are exercised exactly as in production.
"""

from __future__ import annotations

import asyncio
import json
import socket
import threading
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route
from starlette.types import ASGIApp

STARTUP_TIMEOUT_S = 10.0


class LiveServer:
    """Run an ASGI app with uvicorn on a free port of 127.0.0.1 in a daemon thread."""

    def __init__(self, app: ASGIApp) -> None:
        # Binding the socket ourselves (port 0) avoids racing other tests for a free port.
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self._sock.getsockname()[1]}"
        config = uvicorn.Config(app, log_level="warning", lifespan="auto", access_log=False)
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(
            target=self._server.run, kwargs={"sockets": [self._sock]}, daemon=True
        )

    def start(self) -> LiveServer:
        self._thread.start()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        self._server.should_exit = True
        self._thread.join(STARTUP_TIMEOUT_S)
        self._sock.close()


@dataclass(frozen=True)
class Reply:
    """One scripted answer."""

    status: int = 200
    json: Any = None
    headers: dict[str, str] = field(default_factory=dict)
    delay_s: float = 0.0


@dataclass
class Seen:
    """One request as the server received it."""

    method: str
    path: str
    query: dict[str, str]
    headers: dict[str, str]
    body: Any


class Scripted:
    """A server that answers each (method, path) with its replies in turn; the last repeats.

    Unscripted routes answer 404 like FastAPI does.
    """

    def __init__(self) -> None:
        self._replies: dict[tuple[str, str], list[Reply]] = {}
        self.hits: defaultdict[tuple[str, str], int] = defaultdict(int)
        self.seen: list[Seen] = []
        self.url = ""
        self.app = Starlette(
            routes=[
                Route(
                    "/{path:path}",
                    self._answer,
                    methods=["GET", "POST", "PUT", "DELETE", "HEAD", "OPTIONS"],
                )
            ]
        )

    def on(self, method: str, path: str, *replies: Reply) -> Scripted:
        self._replies[(method, path)] = list(replies)
        return self

    async def _answer(self, request: Request) -> Response:
        key = (request.method, request.url.path)
        raw = await request.body()
        self.seen.append(
            Seen(
                request.method,
                request.url.path,
                dict(request.query_params),
                {k.lower(): v for k, v in request.headers.items()},
                request_json(raw),
            )
        )
        replies = self._replies.get(key)
        if not replies:
            return JSONResponse({"detail": "Not Found"}, status_code=404)
        reply = replies[min(self.hits[key], len(replies) - 1)]
        self.hits[key] += 1
        if reply.delay_s:
            await asyncio.sleep(reply.delay_s)
        return JSONResponse(reply.json, status_code=reply.status, headers=reply.headers)


def request_json(raw: bytes) -> Any:
    return json.loads(raw) if raw else None


class DroppingServer:
    """Reads each request, then hangs up without answering: the request did reach a server,
    so only idempotent methods may be resent. Counts the requests it swallowed."""

    def __init__(self) -> None:
        self._sock = socket.create_server(("127.0.0.1", 0))
        self._sock.settimeout(0.1)
        self.url = f"http://127.0.0.1:{self._sock.getsockname()[1]}"
        self.requests = 0
        self.idempotency_keys: list[str | None] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> DroppingServer:
        self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._thread.join(STARTUP_TIMEOUT_S)
        self._sock.close()

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            with conn:
                conn.settimeout(1.0)
                data = b""
                # Headers first; the tiny test bodies arrive in the same segments.
                while b"\r\n\r\n" not in data:
                    chunk = conn.recv(65536)
                    if not chunk:
                        break
                    data += chunk
                if data:
                    self.requests += 1
                    head = data.split(b"\r\n\r\n", 1)[0].decode("latin-1").lower()
                    keys = [
                        line.split(":", 1)[1].strip()
                        for line in head.split("\r\n")
                        if line.startswith("idempotency-key:")
                    ]
                    self.idempotency_keys.append(keys[0] if keys else None)


# Wire bodies shared by the tests.
SUMMARY: dict[str, Any] = {
    "algorithm": "dtaa",
    "seed": 0,
    "objective": 30.0,
    "lower_bound": 30.0,
    "q": 1.0,
    "paper_lower_bound": 30.0,
    "paper_q": 1.0,
    "routes": {"V1": ["T1", "T2"]},
    "runtime_s": {"cost_matrix": 0.0, "assignment": 0.001},
}
FEATURES: dict[str, Any] = {
    "type": "FeatureCollection",
    "features": [
        {
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": [[0, 0], [10, 0], [20, 0]]},
            "properties": {
                "role": "route",
                "vehicle": "V1",
                "capability": "A",
                "speed": 1.0,
                "targets": ["T1", "T2"],
                "travel_time": 30.0,
                "eta": [0.0, 10.0, 30.0],
                "heading": [0.0, 0.0, None],
                "leg_times": [10.0, 20.0],
            },
        }
    ],
    "summary": SUMMARY,
}
TINY_SCENARIO: dict[str, Any] = {
    "name": "tiny",
    "targets": [
        {"id": "T1", "position": [10, 0], "demands": ["A"]},
        {"id": "T2", "position": [20, 0], "demands": ["A"]},
    ],
    "vehicles": [{"id": "V1", "position": [0, 0], "capability": "A", "speed": 1.0}],
    "cost_matrix": {
        "nodes": ["T1", "T2", "V1"],
        "times": [[0, 10, 10], [10, 0, 20], [10, 20, 0]],
    },
}


def status_body(state: str, progress: float, error: dict[str, Any] | None = None) -> dict:
    return {"id": "j1", "status": state, "progress": progress, "error": error}
