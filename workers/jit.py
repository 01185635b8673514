"""numba's ``njit`` with an on-disk cache that works for any install.

numba caches compiled code next to the source by default; an installed package (site-packages
owned by root, a read-only image) cannot write there. Unless the user chose
``NUMBA_CACHE_DIR``, the cache goes to ``DRIFTFLEET_NUMBA_CACHE_DIR``, else the user's cache
directory (``$XDG_CACHE_HOME`` or ``~/.cache``)/driftfleet/numba, else a per-user folder in the
temporary directory: the first of these that can be created and written.

numba files a kernel's cache under a hash of its source file's absolute path, so a moved or
second checkout (or a virtualenv at another path) compiled everything again. Here the
kernels of `driftfleet.workers` (planning and assignment alike) are filed under a hash of
the source file's *content* instead (`ContentCacheLocator`): any copy of the same code finds
the same compiled kernels, and copies of different code do not overwrite each other. numba
still checks its own key (the function's bytecode, the CPU, numba's version) before it
loads a kernel.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path
from typing import Any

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

_HERE = Path(__file__).resolve().parent


def cache_subdir(source: str | os.PathLike[str]) -> str:
    """The folder (inside numba's cache dir) of the kernels defined in ``source``: its name
    and a hash of its content, not of where it lies."""
    path = Path(source)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:20]
    return f"driftfleet-{path.stem}-{digest}"


def _content_locator() -> type | None:
    """numba's user-dir cache locator, filing this package's kernels by content (None if
    this numba has no such class: its default, path-keyed, locator then applies)."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - numba without the caching module
        return None
    base = getattr(caching, "UserProvidedCacheLocator", None) or getattr(
        caching, "_UserProvidedCacheLocator", None
    )
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    if base is None or impl is None:  # pragma: no cover - a numba that moved them
        return None

    class ContentCacheLocator(base):  # type: ignore[misc, valid-type]
        def __init__(self, py_func: object, py_file: str) -> None:
            super().__init__(py_func, py_file)
            where = numba.config.CACHE_DIR  # type: ignore[attr-defined]
            self._cache_path = os.path.join(where, cache_subdir(py_file))

        @classmethod
        def from_function(cls, py_func: object, py_file: str) -> object:
            try:
                if not Path(py_file).resolve().is_relative_to(_HERE):
                    return None
            except OSError:
                return None
            return super().from_function(py_func, py_file)

    impl._locator_classes.insert(0, ContentCacheLocator)
    return ContentCacheLocator


ContentCacheLocator = _content_locator()


def _loading_cache() -> type | None:
    """numba's function cache, minus the full context refresh before a load.

    numba refreshes its whole target context (it imports and registers every lowering of
    numpy, typed containers, jitclasses...: about 0.3 s) before it even looks in the cache;
    loading a compiled kernel needs only the runtime (NRT) that its code links to. The
    refresh happens anyway, in numba's compiler, whenever something must be compiled. None
    if this numba has no such class (its own cache then applies)."""
    try:
        from numba.core.caching import FunctionCache
        from numba.core.runtime import rtsys
    except ImportError:  # pragma: no cover - numba without these modules
        return None
    needed = ("_load_overload", "_guard_against_spurious_io_errors")
    if not all(hasattr(FunctionCache, a) for a in needed):
        return None  # pragma: no cover - a numba whose cache changed

    class LoadingCache(FunctionCache):
        def load_overload(self, sig: Any, target_context: Any) -> Any:
            rtsys.initialize(target_context)
            with self._guard_against_spurious_io_errors():
                return self._load_overload(sig, target_context)

    return LoadingCache


LoadingCache = _loading_cache()


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``; a cached kernel (``cache=True``) loads without refreshing numba's
    whole target context (`LoadingCache`)."""
    if args:  # @njit on a function: not cached
        return numba.njit(*args, **options)

    def decorate(fn: Any) -> Any:
        dispatcher = numba.njit(**options)(fn)
        if options.get("cache") and LoadingCache is not None:
            dispatcher._cache = LoadingCache(dispatcher.py_func)
        return dispatcher

    return decorate
