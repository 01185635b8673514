"""Compile (or load from numba's cache) every kernel a job can use, ahead of the first job.

The numba kernels are the any-angle planner's (the stencil planner runs scipy's Dijkstra):
the searches of both directions (``_fields``: time-to-go and forward fields), the refined
legs of the matrix in both directions (``_legs``) and of the routes (``_chain``, which
``_legs`` runs for every leg). Each is compiled for the one signature the planner calls it
with (every argument is normalised: C-contiguous, read-only, fixed dtypes), whatever the
field kind, planner options or thread count, so one tiny job of each kind covers every job.

With an empty cache and an idle second core the kernels compile in two processes at once: a
helper process compiles the searches (``_fields``, into the cache) while this one compiles
the leg kernels (``_legs`` and ``_chain``), then loads the searches from the cache. Each
process compiles the helpers both halves share (segment times, line of sight), so the pair
costs about a third more CPU than one process, for about a third less waiting; on a busy
machine (less than half a core idle beside this process, watched for a tenth of a second)
there is no core to gain and it compiles here alone.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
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


SEARCH_HELPER = (
    "from driftfleet.workers.planning.warm_up import compile_searches; compile_searches()"
)
"""What the helper process runs by default: the searches (`warm_up`'s ``helper``)."""


def _search_helper(code: str = SEARCH_HELPER) -> subprocess.Popen[bytes] | None:
    """Start ``code`` (`compile_searches`, and whatever a caller adds) in a helper process
    when both halves must be compiled, a disk cache can pass the result on and a second core
    is idle; None otherwise."""
    where = getattr(jit.numba.config, "CACHE_DIR", "")
    k = kernels()
    if not where or in_cache(k["_fields"]) or in_cache(k["_legs"], k["_chain"]):
        return None
    if _idle_cores() < 0.5:  # no core to spare: a second process would only add CPU
        return None
    try:
        return subprocess.Popen(
            [sys.executable, "-c", code],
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
    parallel: bool = True, helper: str = SEARCH_HELPER, time: bool = False
) -> dict[str, str]:
    """Load (or, with an empty cache, compile) every kernel now, on a tiny raster, so that
    the first job (or every RQ work-horse forked afterwards) starts with them in memory.

    Parameters
    ----------
    parallel : bool
        With an empty cache, compile the searches in a helper process meanwhile when a
        second core is idle (see the module doc).
    helper : str
        The Python code that helper process runs: `SEARCH_HELPER`, or that and more (the
        pipeline's `kernels.warm_up` adds the assignment's kernel, which this package may
        not import).
    time : bool
        The kernels of missions in time too (`TIME_KERNELS`; about 25 s to compile, here,
        after the others), for a worker or an image that may get such a mission.

    Returns
    -------
    dict
        Per kernel: ``"compiled"`` (and saved in the cache, here or by the helper process),
        ``"loaded"`` (from the cache) or ``"in memory"`` (this process had it already).
    """
    before = _counts(time)
    process = _search_helper(helper) if parallel else None
    if process is not None:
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
