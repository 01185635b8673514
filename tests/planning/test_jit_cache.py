"""Where numba caches the compiled planner: somewhere writable for any install."""

import os
import tempfile
from pathlib import Path

import numba
from driftfleet.workers import jit


def test_the_users_numba_cache_dir_wins(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    assert jit.cache_dir() == str(tmp_path / "mine")


def test_driftfleet_cache_dir_then_the_users_cache_then_temp(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("DRIFTFLEET_NUMBA_CACHE_DIR", str(tmp_path / "df"))
    assert jit.cache_dir() == str(tmp_path / "df")
    monkeypatch.delenv("DRIFTFLEET_NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.cache_dir() == str(tmp_path / "xdg" / "driftfleet" / "numba")
    # An unusable user cache (here a file where the folder should be) falls back to temp.
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    chosen = Path(jit.cache_dir())
    assert chosen.parent == Path(tempfile.gettempdir()) and chosen.is_dir()


def test_the_active_cache_dir_is_writable():
    active = os.environ.get("NUMBA_CACHE_DIR") or numba.config.CACHE_DIR
    assert active and os.access(active, os.W_OK)


def test_warm_up_loads_the_kernels_a_forked_worker_inherits() -> None:
    import time

    from driftfleet.workers.planning.warm_up import warm_up

    warm_up()
    started = time.perf_counter()
    warm_up()  # loaded: the second call runs the tiny search only
    assert time.perf_counter() - started < 0.5
