"""Fixtures for the SDK tests: live uvicorn servers, a scripted server, a closed port."""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator

import pytest
from starlette.types import ASGIApp

from tests.clients.servers import LiveServer, Scripted


@pytest.fixture
def serve() -> Iterator[Callable[[ASGIApp], str]]:
    """Start apps on live servers for this test; returns each one's base URL."""
    servers: list[LiveServer] = []

    def start(app: ASGIApp) -> str:
        servers.append(LiveServer(app).start())
        return servers[-1].url

    yield start
    for server in servers:
        server.stop()


@pytest.fixture
def scripted(serve: Callable[[ASGIApp], str]) -> Scripted:
    """A scripted server, already listening at ``.url``."""
    server = Scripted()
    server.url = serve(server.app)
    return server


@pytest.fixture
def closed_port_url() -> str:
    """A URL on which nothing listens, so connecting is refused at once."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}"


@pytest.fixture
def delays() -> list[float]:
    """Pass ``delays.append`` as a client's ``sleep`` to record backoff without waiting."""
    return []


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"
