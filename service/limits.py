"""The body-reading layer: size limit, gzip request bodies and a read deadline, applied as the
app reads the body (so a route that refuses a request first, e.g. for a missing API key, never
reads it).

- **Size.** A declared Content-Length over the limit is 413 before anything is read; otherwise
  the bytes are counted as they arrive, and the 413 comes as soon as they pass the limit.
- **Encoding.** ``Content-Encoding: gzip`` bodies are decompressed as they arrive, and the
  limit applies to the *decompressed* bytes, never producing more than the limit plus one
  chunk: a gzip bomb costs the limit in memory and is refused at once. Other encodings: 415.
- **Deadline.** The whole body must arrive within ``timeout_s`` of the app's first read, else
  408: a client trickling its body cannot hold a request (and its memory) open. The server
  (`service.connections`) closes connections whose headers or body stall as a backstop.

Every refusal carries ``Connection: close``: the rest of the body is never read, so the
connection cannot serve another request.
"""

from __future__ import annotations

import time
import zlib
from typing import Any

import anyio
from driftfleet.service.errors import ServiceError, error_json

Scope = dict[str, Any]
CLOSE = {"Connection": "close"}
IDENTITY = (b"", b"identity")
GZIP = (b"gzip", b"x-gzip")


class _Gunzip:
    """Incremental gzip decoding (several members too) that never outputs past a budget."""

    def __init__(self) -> None:
        self.decoder = zlib.decompressobj(16 + zlib.MAX_WBITS)

    def feed(self, data: bytes, room: int) -> bytes:
        """Up to ``room + 1`` decompressed bytes of ``data`` (more than ``room`` means over
        the limit: the caller refuses, so what was not decoded does not matter)."""
        out = b""
        while data:
            out += self.decoder.decompress(data, room + 1 - len(out))
            if len(out) > room or not self.decoder.eof:
                break
            data = self.decoder.unused_data  # a further gzip member
            if data:
                self.decoder = zlib.decompressobj(16 + zlib.MAX_WBITS)
        return out

    @property
    def complete(self) -> bool:
        return bool(self.decoder.eof)


class BodyLimits:
    """ASGI middleware enforcing the size limit, gzip decoding and the read deadline on
    request bodies (see the module docstring)."""

    def __init__(
        self, app: Any, max_bytes: int, timeout_s: float, overrides: dict[str, int] | None = None
    ) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.timeout_s = timeout_s
        self.overrides = overrides or {}
        """A path prefix's own limit (dataset uploads are larger)."""

    async def __call__(self, scope: Scope, receive: Any, send: Any) -> None:
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        path = str(scope.get("path", ""))
        limit = next(
            (n for prefix, n in self.overrides.items() if path.startswith(prefix)), self.max_bytes
        )
        headers = dict(scope.get("headers") or [])
        encoding = headers.get(b"content-encoding", b"").strip().lower()
        if encoding not in IDENTITY + GZIP:
            await self._refuse(
                send,
                415,
                "unsupported_encoding",
                f"Content-Encoding {encoding.decode('latin-1')!r} is not "
                "supported; send identity or gzip",
            )
            return
        declared = headers.get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            await self._refuse(send, 413, "payload_too_large", too_large(limit))
            return
        gunzip = _Gunzip() if encoding in GZIP else None
        if gunzip is not None:
            # The app sees the decoded body: its length is unknown until it is read.
            scope = dict(
                scope,
                headers=[
                    (k, v)
                    for k, v in scope["headers"]
                    if k not in (b"content-encoding", b"content-length")
                ],
            )
        await self.app(scope, self._reader(receive, gunzip, limit), send)

    def _reader(self, receive: Any, gunzip: _Gunzip | None, limit: int) -> Any:
        deadline: float | None = None
        size = 0
        finished = False

        async def read() -> dict[str, Any]:
            nonlocal deadline, size, finished
            if finished:  # after the body: only a disconnect can come
                message: dict[str, Any] = await receive()
                return message
            now = time.monotonic()
            deadline = now + self.timeout_s if deadline is None else deadline
            with anyio.move_on_after(deadline - now) as waited:
                message = await receive()
            if waited.cancelled_caught:
                raise ServiceError(
                    408,
                    "body_timeout",
                    f"request body not received within {self.timeout_s:g} s",
                    headers=CLOSE,
                )
            if message["type"] != "http.request":
                return message
            chunk = message.get("body", b"")
            more = message.get("more_body", False)
            if gunzip is not None:
                try:
                    chunk = gunzip.feed(chunk, limit - size)
                except zlib.error as exc:
                    raise ServiceError(
                        400, "invalid_gzip", f"invalid gzip body: {exc}", headers=CLOSE
                    ) from exc
                if not more and not gunzip.complete and size + len(chunk) <= limit:
                    raise ServiceError(400, "invalid_gzip", "truncated gzip body", headers=CLOSE)
            size += len(chunk)
            if size > limit:
                raise ServiceError(413, "payload_too_large", too_large(limit), headers=CLOSE)
            finished = not more
            return {"type": "http.request", "body": chunk, "more_body": more}

        return read

    async def _refuse(self, send: Any, status: int, code: str, message: str) -> None:
        body = error_json(code, message)
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def too_large(limit: int) -> str:
    return f"request body exceeds the limit of {limit} bytes"
