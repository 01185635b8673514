"""The HTTP server's connection guard: deadlines for headers and bodies, and a connection cap.

uvicorn times out idle keep-alive connections but not a connection that sends its headers (or
its body) slowly, nor one that never sends anything: each holds a descriptor for as long as
the client likes, and a few hundred exhaust the process's limit. `guarded_protocol` adds, per
connection, a deadline for the request's headers (from the connection's start or the previous
response) and one for its body (from the headers on), and closes the connection when either
passes; and it closes new connections at once while ``max_connections`` are open. The app
answers a slow body 408 itself a little earlier (``service.limits``); this is the backstop,
and it also covers bodies the app never reads (e.g. after a 401).
"""

from __future__ import annotations

import asyncio
from typing import Any

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

BODY_GRACE_S = 1.0
"""The app's own 408 comes first; the connection is closed this much later."""


class _GuardedH11Protocol(H11Protocol):
    headers_timeout_s = 10.0
    body_timeout_s = 20.0
    max_connections = 200

    _phase: str | None = None
    _timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        if len(self.connections) > self.max_connections:
            self.logger.warning(
                "connection cap of %d reached: closing a new connection", self.max_connections
            )
            transport.close()
            return
        self._watch()

    def handle_events(self) -> None:
        super().handle_events()
        self._watch()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._watch()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel()
        super().connection_lost(exc)

    def _watch(self) -> None:
        """(Re)arm the deadline for what the connection is waiting for from the client."""
        state = self.conn.their_state
        phase = "headers" if state is h11.IDLE else "body" if state is h11.SEND_BODY else None
        if phase == self._phase:
            return
        self._cancel()
        self._phase = phase
        if phase is not None and not self.transport.is_closing():
            delay = (
                self.headers_timeout_s
                if phase == "headers"
                else (self.body_timeout_s + BODY_GRACE_S)
            )
            self._timer = self.loop.call_later(delay, self._expire, phase)

    def _cancel(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None

    def _expire(self, phase: str) -> None:
        self._timer = None
        if not self.transport.is_closing():
            self.logger.info("closing a connection whose %s did not arrive in time", phase)
            self.transport.close()


def guarded_protocol(
    headers_timeout_s: float, body_timeout_s: float, max_connections: int
) -> type[Any]:
    """An h11 protocol class for uvicorn (``http=``) with these deadlines and cap."""
    return type(
        "GuardedH11Protocol",
        (_GuardedH11Protocol,),
        {
            "headers_timeout_s": headers_timeout_s,
            "body_timeout_s": body_timeout_s,
            "max_connections": max_connections,
        },
    )
