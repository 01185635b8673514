"""Compile (or load from numba's cache) every kernel a job can use, ahead of the first job.

The numba kernels are the any-angle planner's (the stencil planner runs scipy's Dijkstra):
the searches of both directions (``_fields``: time-to-go and forward fields), the refined
legs of the matrix in both directions (``_legs``) and of the routes (``_chain``, which
``_legs`` runs for every leg). Each is compiled for the one signature the planner calls it
with (every argument is normalised: C-contiguous, read-only, fixed dtypes), whatever the
field kind, planner options or thread count, so one tiny job of each kind covers every job.

With an empty cache and an idle second core the kernels compile in two processes at once,
passing pieces to each other through the disk cache (numba loads a callee from the cache
when a caller's compile needs it). The pieces are the parts of the leg kernels and the
functions the searches share with them (`PIECES`), each compiled for the types a job calls
it with (`piece_types`). This process compiles the line of sight, the polyline and the
refinement, then the legs; the helper compiles the segment time and the start join (the
pieces the legs wait for) first, then its caller's other kernels (the bound's) and the
searches. Each waits for a piece of the other's only while the other runs, and compiles it
itself otherwise: the code is the same either way. The helper is a fork of this process
where the OS has ``fork`` and this process runs no other thread (it starts at once, with
every module imported), else a fresh interpreter. On a busy machine (less than half a core
idle beside this process, watched for a tenth of a second) there is no core to gain and
it compiles here alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from driftfleet.workers import jit
from driftfleet.workers.planning import anyangle
from driftfleet.workers.planning.anyangle import AnyAngleGrid
from driftfleet.workers.planning.fields import LinearField
from driftfleet.workers.planning.grid import PlanningSpec, Region
from driftfleet.workers.planning.planner import (
    build_planner,
    origin_fields,
    target_fields,
    times_from,
    times_to,
)
from driftfleet.workers.planning.routes import route, route_from

KERNELS = ("_fields", "_legs", "_chain")
"""The kernels called from Python (their callees are compiled into them)."""
HERE = ("_clear", "_polyline", "_refine")
"""The pieces `warm_up`'s own process compiles before the legs (the line of sight, which
the helper's start join waits for, the polyline and the refinement)."""
THERE = ("_segment_time", "_start")
"""The pieces the helper process compiles first (the legs wait for them)."""
PIECES = HERE + THERE
"""Every function compiled as a piece of its own for the other process: the parts of
``_chain`` and the segment time and line of sight, which the searches call too."""
TIME_KERNELS = ("_lines_t", "_route_t", "_max_current")
"""The kernels of a mission in a time-varying current (`time_search`; either planner): a
line's searches and flown legs, a leg's replay, and the fastest current of a field."""


def kernels(time: bool = False) -> dict[str, Any]:
    """The numba dispatchers of `KERNELS` (and `TIME_KERNELS` with ``time``), by name."""
    out = {name: getattr(anyangle, name) for name in KERNELS}
    if time:
        from driftfleet.workers.planning import time_search

        out.update({name: getattr(time_search, name) for name in TIME_KERNELS})
    return out


def cached(time: bool = False) -> bool:
    """Whether numba's cache holds an index for every kernel (then the first job loads them,
    in about a second, instead of compiling them). False when it cannot tell."""
    return in_cache(*kernels(time).values())


def _counts(time: bool = False) -> dict[str, tuple[int, int]]:
    out = {}
    for name, k in kernels(time).items():
        stats = k.stats
        out[name] = (sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
    return out


def _planner() -> AnyAngleGrid:
    spec = PlanningSpec(
        Region(0.0, 0.0, 60.0, 60.0), 10.0, 16, LinearField(((1e-3, 0.0), (0.0, 1e-3)), (0.1, 0.0))
    )
    planner = build_planner(spec, 1.0)
    assert isinstance(planner, AnyAngleGrid)
    return planner


def compile_searches() -> None:
    """Compile (or load) the search kernel alone: what the helper process of `warm_up` runs."""
    planner = _planner()
    target_fields(planner, np.array([[5.0, 5.0]]))
    origin_fields(planner, np.array([[55.0, 55.0]]))


def compile_legs() -> None:
    """Compile (or load) the leg kernels alone. They compile for the argument types, so
    fields that reach nothing (no search run, no ``_fields`` compiled) give them the very
    signatures of a real job's calls."""
    planner = _planner()
    n = int(planner.grid.index.max()) + 1
    times = np.full((1, n), np.inf)
    parent = np.full((1, n), -1, dtype=np.int32)
    roots, points = np.array([[5.0, 5.0]]), np.array([[55.0, 55.0]])
    anyangle.leg_arrays(planner, times, parent, roots, points)
    anyangle.leg_route(planner, times, parent, roots, 0, points[0])
    anyangle.out_leg_arrays(planner, times, parent, points, roots)


def compile_time() -> None:
    """Compile (or load) the time kernels: a line in a tide of two frames, flown at a second
    departure, and a leg's replay (the planners' searches in time share these kernels)."""
    from driftfleet.workers.planning.fields import TimeVaryingField
    from driftfleet.workers.planning.time_search import lines_in_time, route_in_time

    frames = tuple(LinearField(((1e-3, 0.0), (0.0, 1e-3)), (c, 0.0)) for c in (0.1, -0.1))
    spec = PlanningSpec(
        Region(0.0, 0.0, 60.0, 60.0), 10.0, 16, TimeVaryingField((0.0, 600.0), frames)
    )
    planner = build_planner(spec, 1.0)
    start, end = np.array([[5.0, 5.0]]), np.array([[55.0, 55.0]])
    lines_in_time(planner, start, np.zeros(1), end, retimes=np.array([[0.0, 300.0]]))
    route_in_time(planner, start[0], 0.0, end[0])


def piece_types() -> dict[str, tuple[Any, ...]]:
    """The numba signature of each of `PIECES`: the types their callers
    pass them in a job (the planner's normalised arguments: read-only grid and current
    arrays, float64 and int64 scalars, a writable stack and waypoint array)."""
    t = jit.numba.typeof
    f8, i8 = jit.numba.float64, jit.numba.int64
    (index, ix, iy, blocked, csum, *_, prm, uu, vv) = anyangle._args(_planner())[:12]
    grid = (t(blocked), t(csum), f8, f8, f8)  # blocked, csum, origin x, y, cell
    current = (i8, t(prm), t(uu), t(vv))  # kind, parameters, u, v
    stack = t(np.empty((64, 2)))
    floats = t(anyangle._frozen(np.empty((1, 1))))
    parent = anyangle._frozen(np.empty((1, 1), dtype=np.int32))
    fields = (t(parent), t(index), t(ix), t(iy))  # parent chains, vertex index, coordinates
    return {
        "_clear": (f8, f8, f8, f8, *grid, stack),
        "_segment_time": (f8, f8, f8, f8, *current, f8, f8, i8),
        "_polyline": (f8, f8, f8, f8, i8, t(parent[0]), t(ix), t(iy), f8, f8, f8),
        "_start": (f8, f8, i8, floats, floats, *fields, *grid, *current, f8, stack),
        "_refine": (t(np.empty((2, 2))), *grid, *current, f8, stack),
    }


def _compile(*names: str) -> None:
    """Compile (or load) these pieces for their job signature (`piece_types`)."""
    types = piece_types()
    for name in names:
        getattr(anyangle, name).compile(types[name])


AWAIT_S = 60.0
"""The longest either process waits for a piece the other compiles (then compiles it)."""


def _await(names: tuple[str, ...], running: Any) -> bool:
    """Wait until numba's cache holds the pieces ``names``, while ``running()`` (the other
    process) is true and for at most `AWAIT_S`; whether they are there."""
    pieces = [getattr(anyangle, n) for n in names]
    deadline = time.monotonic() + AWAIT_S
    while not in_cache(*pieces):
        if not running() or time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def helper_part(extra: Callable[[], object] | None = None) -> None:
    """What the helper process runs: the pieces `THERE` (the start join once the line of
    sight is in the parent's cache), then ``extra`` (a caller's other kernels), then the
    searches."""
    parent = os.getppid()
    _compile("_segment_time")
    _await(("_clear",), lambda: os.getppid() == parent)
    _compile("_start")
    if extra is not None:
        extra()
    compile_searches()


class _Forked:
    """A forked child, watched as `subprocess.Popen` is (``poll``, ``wait``)."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self) -> int:
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self.returncode


def _fork(extra: Callable[[], object] | None) -> _Forked | None:
    """Run `helper_part` in a fork of this process (output discarded); None where it
    cannot fork safely (no ``fork``, or another thread runs: it could hold a lock the
    child needs)."""
    if not hasattr(os, "fork") or threading.active_count() != 1:
        return None
    try:
        pid = os.fork()
    except OSError:
        return None
    if pid:
        return _Forked(pid)
    code = 1  # pragma: no cover - the child's coverage is not collected
    try:  # pragma: no cover
        quiet = os.open(os.devnull, os.O_WRONLY)
        os.dup2(quiet, 1)
        os.dup2(quiet, 2)
        helper_part(extra)
        code = 0
    finally:  # pragma: no cover
        os._exit(code)


IDLE_SAMPLE_S = 0.1
"""How long `_idle_cores` watches the CPUs (only with an empty cache, before compiling)."""


def _cpu_times() -> tuple[float, float] | None:
    """(idle, total) jiffies of all CPUs since boot (Linux ``/proc/stat``), or None."""
    try:
        with open("/proc/stat") as f:
            fields = [float(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    if len(fields) < 5:
        return None
    return fields[3] + fields[4], sum(fields)  # idle + iowait, all


def _idle_cores() -> float:
    """Cores idle beside this process's own: watched for `IDLE_SAMPLE_S` where the OS tells
    (Linux; this process sleeps meanwhile, so its own core is among the idle ones), else the
    cores minus one minus the load average. The load average lags by a minute: a process
    that has just ended (a previous run, a benchmark) still counts in it as a busy core."""
    cores = os.cpu_count() or 1
    first = _cpu_times()
    if first is not None:
        time.sleep(IDLE_SAMPLE_S)
        second = _cpu_times()
        if second is not None and second[1] > first[1]:
            return cores * (second[0] - first[0]) / (second[1] - first[1]) - 1.0
    try:
        return cores - 1.0 - os.getloadavg()[0]
    except OSError:  # pragma: no cover - no load average on this platform
        return 0.0


def _start_helper(
    extra: Callable[[], object] | None = None, fork: bool = True
) -> _Forked | subprocess.Popen[bytes] | None:
    """Start `helper_part` (with ``extra``, an importable function) in a helper process
    when both halves must be compiled, a disk cache can pass the result on and a second core
    is idle: a fork where `_fork` can (and ``fork``), else a fresh interpreter; None when
    there is no helper."""
    where = getattr(jit.numba.config, "CACHE_DIR", "")
    k = kernels()
    if not where or in_cache(k["_fields"]) or in_cache(k["_legs"], k["_chain"]):
        return None
    if _idle_cores() < 0.5:  # no core to spare: a second process would only add CPU
        return None
    forked = _fork(extra) if fork else None
    if forked is not None:
        return forked
    program = "from driftfleet.workers.planning.warm_up import helper_part; "
    if extra is None:
        program += "helper_part()"
    else:
        program += f"from {extra.__module__} import {extra.__qualname__} as x; helper_part(x)"
    try:
        return subprocess.Popen(
            [sys.executable, "-c", program],
            env={**os.environ, "NUMBA_CACHE_DIR": where},
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:
        return None


def in_cache(*dispatchers: Any) -> bool:
    """Whether numba's disk cache holds an index for each of these dispatchers (any
    package's kernels; False when it cannot tell)."""
    try:
        return all(os.path.exists(k._cache._cache_file._index_path) for k in dispatchers)
    except AttributeError:
        return False


def warm_up(
    parallel: bool = True, extra: Callable[[], object] | None = None, time: bool = False
) -> dict[str, str]:
    """Load (or, with an empty cache, compile) every kernel now, on a tiny raster, so that
    the first job (or every RQ work-horse forked afterwards) starts with them in memory.

    Parameters
    ----------
    parallel : bool
        With an empty cache, compile half of the kernels in a helper process when a second
        core is idle (see the module doc).
    extra : callable, optional
        Other kernels to compile, an importable function: the helper process runs it
        after the pieces the legs wait for (the pipeline's `kernels.warm_up` passes the
        assignment's kernel, which this package may not import). Without a helper the
        caller compiles them itself.
    time : bool
        The kernels of missions in time too (`TIME_KERNELS`; about 15 s to compile, here,
        after the others), for a worker or an image that may get such a mission.

    Returns
    -------
    dict
        Per kernel: ``"compiled"`` (and saved in the cache, here or by the helper process),
        ``"loaded"`` (from the cache) or ``"in memory"`` (this process had it already).
    """
    before = _counts(time)
    process = _start_helper(extra) if parallel else None
    if process is not None:
        running = lambda: process.poll() is None  # noqa: E731
        _compile("_clear", "_polyline")
        _await(("_segment_time",), running)
        _compile("_refine")
        _await(("_start",), running)
        compile_legs()
    helped = process is not None and process.wait() == 0
    planner = _planner()
    fields = target_fields(planner, np.array([[5.0, 5.0]]))
    out = origin_fields(planner, np.array([[55.0, 55.0]]))
    times_from(planner, fields, np.array([[55.0, 55.0]]))
    route(planner, fields, 0, np.array([55.0, 55.0]))
    times_to(planner, out, np.array([[5.0, 5.0]]))
    route_from(planner, out, 0, np.array([5.0, 5.0]))
    if time:
        compile_time()
    after = _counts(time)
    report = {}
    for name in after:
        hits = after[name][0] - before[name][0]
        misses = after[name][1] - before[name][1]
        by_helper = helped and name == "_fields" and hits
        report[name] = "compiled" if misses or by_helper else "loaded" if hits else "in memory"
    return report
