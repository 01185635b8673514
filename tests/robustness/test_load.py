"""A short run of benchmarks/bench_load.py (real uvicorn, two real workers, concurrent httpx
clients on loopback): every accepted job succeeds and nothing answers 5xx. No timing asserts;
the full 60 s numbers are in docs/benchmarks.md."""

from __future__ import annotations

from typing import Any

from benchmarks.bench_load import run, table
from tests.helpers.processes import TEST_REDIS_URL


def test_short_load_run(redis_conn: Any) -> None:
    numbers = run(clients=10, seconds=5, workers=2, redis_url=TEST_REDIS_URL)
    print("\n" + table(numbers))
    assert numbers["accepted"] > 0
    assert numbers["server_errors"] == 0 and numbers["transport_errors"] == 0
    assert numbers["refused"] == {}
    assert numbers["succeeded"] == numbers["accepted"], numbers
    assert numbers["failed"] == 0 and numbers["unfinished"] == 0
