"""gzip request bodies that decode to little or nothing (issue 24, attack 5), against a real
`driftfleet serve`: a chunked body of empty gzip members, and a member whose FCOMMENT header
field never ends. Before, the first took 30-41 MB on one connection and slowed health to a
0.35 s median (members decoded one by one on the event loop, never counted); the second took
2.75 GB before its 400. Now both are refused within the first few kB."""

from __future__ import annotations

import gzip
import socket
import statistics
import threading
import time
from typing import Any

import pytest

from tests.robustness.server import rss_mib, serve
from tests.robustness.test_slot_starvation import health

HEAD = (
    b"POST /v1/jobs HTTP/1.1\r\nHost: t\r\nContent-Type: application/json\r\n"
    b"Content-Encoding: gzip\r\nTransfer-Encoding: chunked\r\n\r\n"
)
SEND_LIMIT = 64 * 1024 * 1024
"""Most the attacker sends before giving up (the old server read all of it)."""


@pytest.fixture(scope="module")
def server() -> Any:
    from driftfleet.service.settings import Settings

    from tests.conftest import TEST_REDIS_URL

    settings = Settings(redis_url=TEST_REDIS_URL, queue_name="gzip-attacks")
    with serve(settings) as (url, process):
        yield int(url.rsplit(":", 1)[1]), process


def send_until_answered(port: int, first: bytes, piece: bytes) -> tuple[bytes, int, float]:
    """Send ``first`` then ``piece`` as HTTP chunks until the server answers or closes (at
    most SEND_LIMIT bytes): (the answer, bytes sent, seconds)."""
    chunk = b"%x\r\n%s\r\n" % (len(piece), piece)
    sent = 0
    started = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=5) as sock:
        sock.sendall(HEAD + b"%x\r\n%s\r\n" % (len(first), first))
        sock.setblocking(False)
        answer = b""
        while sent < SEND_LIMIT:
            try:
                sock.send(chunk)
                sent += len(piece)
            except BlockingIOError:
                time.sleep(0.001)
            except OSError:
                break
            try:
                data = sock.recv(65536)
                if not data:
                    break
                answer += data
                if b"\r\n\r\n" in answer:
                    break
            except BlockingIOError:
                continue
            except OSError:
                break
        sock.setblocking(True)
        sock.settimeout(2)
        try:
            while b"}" not in answer and (data := sock.recv(65536)):
                answer += data
        except OSError:
            pass
    return answer, sent, time.monotonic() - started


def test_empty_gzip_members(server: Any) -> None:
    """Many empty members (20 bytes each, 64 kB a chunk): 400 after the 64th member, and
    health keeps answering from other connections meanwhile."""
    port, process = server
    member = gzip.compress(b"")
    polls: list[float] = []
    stop = threading.Event()

    def poll() -> None:
        while not stop.is_set():
            started = time.monotonic()
            assert health(port) == 200
            polls.append(time.monotonic() - started)
            time.sleep(0.05)

    poller = threading.Thread(target=poll, daemon=True)
    before = rss_mib(process.pid)
    poller.start()
    try:
        answers = [
            send_until_answered(port, member, member * (64 * 1024 // len(member))) for _ in range(4)
        ]
    finally:
        stop.set()
        poller.join(5)
    growth = rss_mib(process.pid) - before
    for answer, sent, took in answers:
        assert answer.startswith(b"HTTP/1.1 400"), answer[:300]
        assert b"gzip members" in answer, answer[-300:]
        # What was sent includes what the loopback socket buffers held (a few MB) when the
        # answer came; before, the server read all SEND_LIMIT bytes.
        assert sent < SEND_LIMIT // 4 and took < 2, (sent, took)
    print(
        f"\nempty gzip members: 400 with <= {max(a[1] for a in answers) / 1e3:.0f} kB sent, "
        f"{max(a[2] for a in answers) * 1000:.0f} ms; health median "
        f"{statistics.median(polls) * 1000:.0f} ms over {len(polls)} polls; RSS +{growth:.0f} MiB"
    )
    assert polls and max(polls) < 0.5, polls
    assert growth < 50


def test_endless_fcomment(server: Any) -> None:
    """A member header with FCOMMENT set whose comment never ends: 400 after 4 kB."""
    port, process = server
    header = b"\x1f\x8b\x08\x10\x00\x00\x00\x00\x00\xff"  # FLG.FCOMMENT, then the comment
    before = rss_mib(process.pid)
    answer, sent, took = send_until_answered(port, header, b"x" * 65536)
    growth = rss_mib(process.pid) - before
    print(f"\nendless FCOMMENT: {answer[:12]!r} after {sent / 1e3:.0f} kB, {took * 1000:.0f} ms")
    assert answer.startswith(b"HTTP/1.1 400") and b"gzip header" in answer, answer[:300]
    assert took < 2 and growth < 50, (took, growth)
