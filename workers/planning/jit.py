"""numba's ``njit`` with an on-disk cache that works for any install.

numba caches compiled code next to the source by default; an installed package (site-packages
owned by root, a read-only image) cannot write there. Unless the user chose
``NUMBA_CACHE_DIR``, the cache goes to ``DRIFTFLEET_NUMBA_CACHE_DIR``, else the user's cache
directory (``$XDG_CACHE_HOME`` or ``~/.cache``)/driftfleet/numba, else a per-user folder in the
temporary directory: the first of these that can be created and written.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numba


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def cache_dir() -> str:
    """The directory numba caches compiled kernels in (chosen as the module doc says)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    home_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    uid = os.getuid() if hasattr(os, "getuid") else 0
    for candidate in (
        os.environ.get("DRIFTFLEET_NUMBA_CACHE_DIR"),
        home_cache / "driftfleet" / "numba",
        Path(tempfile.gettempdir()) / f"driftfleet-numba-{uid}",
    ):
        if candidate and _writable(Path(candidate)):
            return str(candidate)
    return ""  # numba then keeps compiled code in memory only


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = cache_dir()  # type: ignore[attr-defined]

njit = numba.njit
