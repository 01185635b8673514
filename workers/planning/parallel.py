"""How many threads one job's planning uses, and running independent pieces on them.

The per-target searches of a job are independent, and the numba kernels release the GIL
(``nogil=True``), so a thread pool runs them side by side. Each piece writes its own rows of
preallocated outputs with the very code one thread would run, so results are bit for bit
those of one thread whatever the thread count.

Pure planning code never reads the environment: the entry points (CLI, embedded executor,
RQ worker) read ``DRIFTFLEET_THREADS`` from their settings and call `set_threads` (the
process default, 1 unless set) or wrap a job in `using_threads`; a planning function's own
``threads`` argument wins over both.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from contextvars import ContextVar

_default = 1
_current: ContextVar[int | None] = ContextVar("driftfleet_planning_threads", default=None)
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_lock = threading.Lock()


def machine_threads() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def set_threads(n: int) -> None:
    """Set the process's default thread count for planning (at least 1)."""
    global _default
    _default = max(1, int(n))


def get_threads(threads: int | None = None) -> int:
    """``threads`` if given, else the count `using_threads` set here, else the default."""
    if threads is None:
        threads = _current.get()
    return max(1, int(_default if threads is None else threads))


@contextmanager
def using_threads(n: int | None) -> Iterator[None]:
    """Plan on ``n`` threads inside the block (this thread and its context only)."""
    token = _current.set(None if n is None else max(1, int(n)))
    try:
        yield
    finally:
        _current.reset(token)


def _executor(size: int) -> ThreadPoolExecutor:
    """One shared pool, grown to the largest count asked for (idle threads cost nothing)."""
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < size:
            old = _pool
            _pool = ThreadPoolExecutor(max_workers=size, thread_name_prefix="driftfleet-plan")
            _pool_size = size
            if old is not None:
                old.shutdown(wait=False)
        return _pool


def _forget_pool() -> None:
    # A forked child (an RQ work-horse) inherits the pool object but not its threads.
    global _pool, _pool_size
    _pool, _pool_size = None, 0


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def run_pieces(
    count: int, run: Callable[[int, int], None], threads: int | None = None, per_thread: int = 4
) -> None:
    """Call ``run(lo, hi)`` over ``[0, count)`` cut into contiguous pieces, on
    ``get_threads(threads)`` threads, this one included (this one alone when that is 1).
    About ``per_thread`` pieces per thread, taken in turn as threads get free, so that uneven
    pieces even out. The first exception a piece raises is raised here, once every thread
    has stopped."""
    n = min(get_threads(threads), count)
    if n <= 1:
        if count:
            run(0, count)
        return
    pieces = min(count, n * per_thread)
    bounds = [count * i // pieces for i in range(pieces + 1)]
    todo = iter(itertools.pairwise(bounds))
    take = threading.Lock()

    def work() -> None:
        while True:
            with take:
                piece = next(todo, None)
            if piece is None:
                return
            run(*piece)

    pool = _executor(n - 1)
    helpers = [pool.submit(work) for _ in range(n - 1)]
    error: BaseException | None = None
    try:
        work()
    except BaseException as exc:
        error = exc
        with take:  # let the helpers stop after their current piece
            for _ in todo:
                pass
    for helper in helpers:
        failed = helper.exception()
        if failed is not None and error is None:
            error = failed
    if error is not None:
        raise error
