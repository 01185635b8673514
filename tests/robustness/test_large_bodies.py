"""Large bodies against a real server: eight concurrent 3.5 MB scenarios are validated off
the event loop (health keeps answering within 0.5 s, the API's memory stays bounded), and a
300 MiB gzip bomb is refused 413 at once without the memory."""

from __future__ import annotations

import gzip
import json
import threading
import time
import zlib
from typing import Any

import httpx
import numpy as np
import pytest

from tests.conftest import small_scenario
from tests.robustness.server import rss_mib, serve

HEALTH_BOUND_S = 0.5
"""Issue 15's bound for health while large bodies are validated (before: 2.5 s median)."""
HEALTH_OUTLIER_S = 2.0
"""On a machine shared with other jobs any process can lose the CPU for a while: 95 % of the
polls must meet the bound, and none may come near the former stalls (6.9 s)."""
CONCURRENT = 8


def large_request(target_bytes: int = 3_500_000) -> bytes:
    """A valid job request of about ``target_bytes``: islands of 1,000 vertices each."""
    rng = np.random.default_rng(0)
    s = small_scenario()
    s["obstacles"] = []
    body = b""
    while len(body) < target_bytes:
        angle = np.sort(rng.uniform(0, 2 * np.pi, 1000))
        radius = np.where(np.arange(1000) % 2 == 0, 6.0, 2.0)
        centre = rng.uniform([100, 100], [900, 900])
        # Away from the scenario's targets and vehicles (all at multiples of 100 + 0..50).
        centre = np.floor(centre / 100) * 100 + 75
        vertices = np.round(
            centre + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)]), 1
        )
        s["obstacles"].append({"kind": "polygon", "vertices": vertices.tolist()})
        if len(s["obstacles"]) % 20 == 0:
            body = json.dumps({"scenario": s}).encode()
    return json.dumps({"scenario": s}).encode()


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Any:
    from driftfleet.service.settings import Settings

    from tests.conftest import TEST_REDIS_URL

    settings = Settings(redis_url=TEST_REDIS_URL, queue_name="large-bodies")
    with serve(settings) as (url, process):
        yield url, process


def test_health_answers_while_large_bodies_are_validated(server: tuple[str, Any]) -> None:
    url, process = server
    body = large_request()
    assert 3_000_000 < len(body) < 4_194_304
    headers = {"content-type": "application/json"}
    with httpx.Client(timeout=60) as warm:  # the first large body starts the processes
        assert warm.post(f"{url}/v1/jobs", content=body, headers=headers).status_code == 202
    rss_before = rss_mib(process.pid)
    statuses: list[int] = []

    def submit() -> None:
        with httpx.Client(timeout=120) as client:
            statuses.append(
                client.post(f"{url}/v1/jobs", content=body, headers=headers).status_code
            )

    threads = [threading.Thread(target=submit) for _ in range(CONCURRENT)]
    for t in threads:
        t.start()
    latencies, peak_rss = [], rss_before
    with httpx.Client(timeout=10) as client:
        while any(t.is_alive() for t in threads):
            started = time.monotonic()
            assert client.get(f"{url}/v1/health").status_code == 200
            latencies.append(time.monotonic() - started)
            peak_rss = max(peak_rss, rss_mib(process.pid))
            time.sleep(0.05)  # a poll every 50 ms while the bodies are being handled
    for t in threads:
        t.join()
    rss_after = rss_mib(process.pid)
    ordered = sorted(latencies)
    p95 = ordered[int(0.95 * (len(ordered) - 1))]
    print(
        f"\nhealth during {CONCURRENT} x {len(body) / 1e6:.1f} MB bodies: {len(latencies)} "
        f"polls, max {ordered[-1] * 1000:.0f} ms, p95 {p95 * 1000:.0f} ms, median "
        f"{ordered[len(ordered) // 2] * 1000:.0f} ms; API RSS {rss_before:.0f} "
        f"-> peak {peak_rss:.0f} -> {rss_after:.0f} MiB"
    )
    assert statuses == [202] * CONCURRENT, statuses
    assert len(latencies) >= 10
    assert p95 < HEALTH_BOUND_S, ordered
    assert ordered[-1] < HEALTH_OUTLIER_S, ordered
    # The API's process holds the bodies and the canonical texts, never their parsed form.
    assert peak_rss - rss_before < 150, (rss_before, peak_rss)


def gzip_bomb(decompressed: int = 300 << 20) -> bytes:
    compressor = zlib.compressobj(9, zlib.DEFLATED, 16 + zlib.MAX_WBITS)
    zeros = bytes(1 << 20)
    parts = [compressor.compress(zeros) for _ in range(decompressed >> 20)]
    return b"".join(parts) + compressor.flush()


def test_gzip_bomb_is_413_at_once(server: tuple[str, Any]) -> None:
    url, process = server
    bomb = gzip_bomb()
    assert len(bomb) < 1 << 20  # 300 MiB of zeros in well under 1 MiB
    rss_before = rss_mib(process.pid)
    started = time.monotonic()
    r = httpx.post(
        f"{url}/v1/jobs",
        content=bomb,
        timeout=10,
        headers={"content-type": "application/json", "content-encoding": "gzip"},
    )
    took = time.monotonic() - started
    assert r.status_code == 413, r.text
    assert took < 1.0, took
    assert rss_mib(process.pid) - rss_before < 50
    print(f"\ngzip bomb ({len(bomb) / 1e3:.0f} kB -> 300 MiB): 413 in {took * 1000:.0f} ms")


def test_gzip_body_is_accepted(server: tuple[str, Any]) -> None:
    url, _ = server
    body = json.dumps({"scenario": small_scenario()}).encode()
    r = httpx.post(
        f"{url}/v1/jobs",
        content=gzip.compress(body),
        timeout=10,
        headers={"content-type": "application/json", "content-encoding": "gzip"},
    )
    assert r.status_code == 202, r.text
