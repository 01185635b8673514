"""The HTTP server's connection guard: deadlines for headers and bodies, a connection cap
with shedding, and a per-client cap.

uvicorn times out idle keep-alive connections but not a connection that sends its headers (or
its body) slowly, nor one that never sends anything: each holds a descriptor for as long as
the client likes, and a few hundred exhaust the process's limit. `guarded_protocol` adds, per
connection, a deadline for the request's headers (from the connection's start or the previous
response) and one for its body (from the headers on), and closes the connection when either
passes; and it closes new connections at once while ``max_connections`` are open. The app
answers a slow body 408 itself a little earlier (``service.limits``); this is the backstop,
and it also covers bodies the app never reads (e.g. after a 401).

Slots are not first come, first served: sockets that trickle header lines (and reconnect when
cut) would otherwise hold every slot, and new clients would be refused before any API key is
checked. Over ``max_connections`` (or over ``max_per_client`` from one address), the
connection that has waited longest for its client (headers, body, or an idle keep-alive) is
closed to make room; a connection whose request the app is answering is never shed. Only when
every open connection is busy answering is the new one closed at once. So a trickler keeps
its slot only until enough newer connections arrive, and a client that sends its request
promptly is answered.
"""

from __future__ import annotations

import asyncio
from collections import Counter, OrderedDict
from typing import Any, ClassVar

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

BODY_GRACE_S = 1.0
"""The app's own 408 comes first; the connection is closed this much later."""


class _GuardedH11Protocol(H11Protocol):
    headers_timeout_s = 10.0
    body_timeout_s = 20.0
    max_connections = 4096
    max_per_client = 1024

    # Per server (guarded_protocol makes a class per server): the connections waiting for
    # their client, oldest wait first, and the open connections per client address.
    _waiting: ClassVar[OrderedDict[Any, None]] = OrderedDict()
    _clients: ClassVar[Counter[str]] = Counter()

    _phase: str | None = None
    _timer: asyncio.TimerHandle | None = None
    _address: str = ""

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._address = self.client[0] if self.client else ""
        self._clients[self._address] += 1
        if self._clients[self._address] > self.max_per_client and not self._shed(self._address):
            self.logger.warning("per-client cap of %d reached: closing", self.max_per_client)
            transport.close()
            return
        if len(self.connections) > self.max_connections and not self._shed(None):
            self.logger.warning(
                "connection cap of %d reached: closing a new connection", self.max_connections
            )
            transport.close()
            return
        self._watch()

    def _shed(self, address: str | None) -> bool:
        """Close the connection (of ``address``, or any) that has waited longest for its
        client; whether there was one."""
        for other in self._waiting:
            if other is not self and (address is None or other._address == address):
                self.logger.info("slots full: shedding the connection waiting longest")
                other._cancel()
                other._unwait()
                other.transport.close()
                return True
        return False

    def _unwait(self) -> None:
        self._waiting.pop(self, None)

    def handle_events(self) -> None:
        super().handle_events()
        self._watch()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._watch()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel()
        self._unwait()
        if self._address in self._clients:
            self._clients[self._address] -= 1
            if self._clients[self._address] <= 0:
                del self._clients[self._address]
        super().connection_lost(exc)

    def _watch(self) -> None:
        """(Re)arm the deadline for what the connection is waiting for from the client."""
        state = self.conn.their_state
        phase = "headers" if state is h11.IDLE else "body" if state is h11.SEND_BODY else None
        if phase == self._phase:
            return
        self._cancel()
        self._phase = phase
        self._unwait()
        if phase is not None and not self.transport.is_closing():
            self._waiting[self] = None  # its wait starts now: the newest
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
    headers_timeout_s: float,
    body_timeout_s: float,
    max_connections: int,
    max_per_client: int | None = None,
) -> type[Any]:
    """An h11 protocol class for uvicorn (``http=``) with these deadlines and caps (its own
    registry of waiting connections: one class per server)."""
    return type(
        "GuardedH11Protocol",
        (_GuardedH11Protocol,),
        {
            "headers_timeout_s": headers_timeout_s,
            "body_timeout_s": body_timeout_s,
            "max_connections": max_connections,
            "max_per_client": max_per_client or max_connections,
            "_waiting": OrderedDict(),
            "_clients": Counter(),
        },
    )


def raise_descriptor_limit(wanted: int) -> int:
    """Raise this process's soft limit on open files towards ``wanted`` (within the hard
    limit): a connection cap above the soft limit would fail on accept() instead. The limit
    now in force."""
    try:
        import resource
    except ImportError:  # not POSIX
        return wanted
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    target = wanted if hard == resource.RLIM_INFINITY else min(wanted, hard)
    if target > soft:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError):
            pass
    return soft
