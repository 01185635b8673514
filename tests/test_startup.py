"""A fast first run: `driftfleet warm-up`, the kernel cache, and what a local solve imports."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from driftfleet.workers import jit
from driftfleet.workers.planning import warm_up

from tests.helpers.processes import ROOT
from tests.helpers.scenarios import small_scenario
from tests.map_cases import tide_scenario

HEAVY = (
    "matplotlib",
    "xarray",
    "netCDF4",
    "fastapi",
    "uvicorn",
    "pyvrp",
    "httpx",
    "rq",
    "scipy.optimize",
    "driftfleet.paper.study",
    "pydantic_settings",
    "shapely",
    "tqdm",
)
"""What a local solve of a scenario without GeoJSON obstacles or datasets never imports
(``driftfleet.solve`` and the CLI, off a terminal)."""


def _python(code: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=600,
        env={**os.environ, **env},
    )


def test_a_local_solve_imports_no_plotting_netcdf_web_or_hgs_stack(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_scenario()))
    code = (
        "import json, sys, driftfleet\n"
        f"fc = driftfleet.solve(json.load(open({str(path)!r})))\n"
        "assert fc.summary.objective > 0\n"
        f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == []


def test_the_cli_solves_and_writes_geojson_without_the_sdk_client_or_the_heavy_stack(
    tmp_path: Path,
) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_scenario()))
    out = tmp_path / "r.json"
    code = (
        "import json, sys\n"
        "from driftfleet import cli\n"
        f"assert cli.main(['solve', {str(path)!r}, '--out', {str(out)!r}, '--quiet']) == 0\n"
        f"heavy = {(*HEAVY, 'driftfleet_client._client')!r}\n"
        "print(json.dumps([m for m in heavy if m in sys.modules]))\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == []
    assert json.loads(out.read_text())["type"] == "FeatureCollection"


def test_driftfleet_threads_still_reaches_a_local_solve(tmp_path: Path) -> None:
    # The settings load only when the variable is set; then it is validated as before.
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_scenario()))
    code = (
        "import json, driftfleet\n"
        "from driftfleet.workers.planning import parallel\n"
        "seen = []\n"
        "real = parallel.using_threads\n"
        "import driftfleet.inprocess as ip\n"
        "ip.using_threads = lambda n: (seen.append(n), real(n))[1]\n"
        f"driftfleet.solve(json.load(open({str(path)!r})))\n"
        "print(seen[0])\n"
    )
    assert _python(code, DRIFTFLEET_THREADS="3").stdout.strip() == "3"
    bad = _python(code, DRIFTFLEET_THREADS="0")
    assert bad.returncode != 0 and "threads" in bad.stderr


def _cli_warm_up() -> str:
    """Run `driftfleet warm-up` in a fresh process; what it printed."""
    r = subprocess.run(
        [sys.executable, "-m", "driftfleet", "warm-up"],
        cwd=ROOT,
        text=True,
        capture_output=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


def _fresh_solve(tmp_path: Path, **env: str) -> tuple[dict[str, int], dict[str, int], bool]:
    """Solve the small scenario in a fresh process: every numba dispatcher of the planner's
    cache misses (top-level or inner: none may compile on a warm cache), each kernel's
    cache hits, and whether `warm_up.cached` says the cache is full."""
    path = tmp_path / "s.json"
    path.write_text(json.dumps(small_scenario()))
    code = (
        "import json, numba, driftfleet\n"
        "from driftfleet.workers.planning import anyangle, warm_up\n"
        f"driftfleet.solve(json.load(open({str(path)!r})))\n"
        "ds = [getattr(anyangle, n) for n in dir(anyangle)]\n"
        "ds = [d for d in ds if isinstance(d, numba.core.registry.CPUDispatcher)]\n"
        "misses = {d.__name__: sum(d.stats.cache_misses.values()) for d in ds}\n"
        "hits = {n: sum(warm_up.kernels()[n].stats.cache_hits.values()) for n in warm_up.KERNELS}\n"
        "print(json.dumps([misses, hits, warm_up.cached()]))\n"
    )
    r = _python(code, **env)
    assert r.returncode == 0, r.stderr
    misses, hits, cached = json.loads(r.stdout.strip().splitlines()[-1])
    return misses, hits, cached


def test_warm_up_then_a_fresh_solve_compiles_nothing(tmp_path: Path) -> None:
    out = _cli_warm_up()
    for name in warm_up.KERNELS:
        assert name in out
    misses, hits, cached = _fresh_solve(tmp_path)
    assert not any(misses.values()), misses
    assert all(hits.values()), hits  # each kernel the solve used came from the cache
    assert cached


def test_warm_up_covers_missions_in_time_and_the_bound(tmp_path: Path) -> None:
    """After `driftfleet warm-up`, a fresh process solving a mission in a tide (the time
    kernels) and computing the LP bound's cuts (the flow kernel) compiles nothing."""
    out = _cli_warm_up()
    for name in (*warm_up.TIME_KERNELS, "rooted_flow"):
        assert name in out
    path = tmp_path / "tide.json"
    path.write_text(json.dumps(tide_scenario()))
    code = (
        "import json, numba, numpy as np, driftfleet\n"
        "from driftfleet.workers.planning import anyangle, time_search\n"
        "from driftfleet.workers.assignment import rooted_flow\n"
        f"driftfleet.solve(json.load(open({str(path)!r})))\n"
        "rooted_flow.warm()\n"
        "ds = [getattr(m, n) for m in (anyangle, time_search, rooted_flow) for n in dir(m)]\n"
        "ds = [d for d in ds if isinstance(d, numba.core.registry.CPUDispatcher)]\n"
        "misses = {d.__name__: sum(d.stats.cache_misses.values()) for d in ds}\n"
        "hits = {d.__name__: sum(d.stats.cache_hits.values()) for d in ds}\n"
        "print(json.dumps([misses, hits]))\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    misses, hits = json.loads(r.stdout.strip().splitlines()[-1])
    assert not {n: c for n, c in misses.items() if c}, misses
    assert hits["_lines_t"] and hits["_route_t"] and hits["rooted_flow"], hits


def test_the_kernel_cache_is_filed_by_content_not_by_path(tmp_path: Path) -> None:
    source = Path(jit.__file__).parent / "planning" / "anyangle.py"
    moved = tmp_path / "elsewhere" / "anyangle.py"
    moved.parent.mkdir()
    shutil.copy(source, moved)
    assert jit.cache_subdir(moved) == jit.cache_subdir(source)
    moved.write_text(source.read_text() + "\n# changed\n")
    assert jit.cache_subdir(moved) != jit.cache_subdir(source)
    from driftfleet.workers.planning import anyangle

    where = anyangle._fields.stats.cache_path
    assert Path(where).name == jit.cache_subdir(source)


def test_the_bound_uses_scipys_own_assignment_solver_without_scipy_optimize() -> None:
    code = (
        "import sys\n"
        "from driftfleet.workers.assignment.lsap import linear_sum_assignment as f\n"
        "assert 'scipy.optimize' not in sys.modules\n"
        "import scipy.optimize\n"
        "assert scipy.optimize.linear_sum_assignment is f\n"
        "print('same')\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "same"


def test_the_cli_does_not_import_the_paper_study_for_other_commands() -> None:
    r = _python(
        "import sys\n"
        "from driftfleet import cli\n"
        "cli.build_parser(with_bench=False).parse_args(['warm-up'])\n"
        "print('driftfleet.paper.study' in sys.modules)\n"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


def test_the_progress_bar_waits_for_the_planner_only_when_a_job_uses_its_kernels() -> None:
    from driftfleet.cli import _needs_kernels

    scenario = small_scenario()
    assert _needs_kernels(scenario)
    assert not _needs_kernels({**scenario, "grid": {**scenario["grid"], "planner": "stencil"}})
    assert not _needs_kernels({**scenario, "cost_matrix": {"nodes": [], "times": []}})
    warm_up.warm_up()
    assert warm_up.cached()  # once warmed up, the label says "loading", not "compiling"


def test_the_legs_helper_compiles_the_very_signatures_a_job_calls() -> None:
    from driftfleet.workers.planning import anyangle

    warm_up.warm_up(parallel=False)  # a real job's calls (loaded or compiled here)
    before = {n: list(k.signatures) for n, k in warm_up.kernels().items()}
    warm_up.compile_legs()  # what the helper process runs on an empty cache
    after = {n: list(k.signatures) for n, k in warm_up.kernels().items()}
    assert after == before
    assert len(anyangle._legs.signatures) == len(anyangle._chain.signatures) == 1


def test_the_pieces_passed_between_the_two_processes_have_the_types_a_job_calls(
    tmp_path: Path,
) -> None:
    """With an empty cache the two compiling processes hand each other the pieces of the leg
    kernels through the cache, compiled for `piece_types`. Those must be the types the leg
    kernels call them with, or the receiver would compile its own copy (a second signature).
    Here the legs compile alone, from scratch (about 6 s), as a job's first call does."""
    code = (
        "import json\n"
        "from driftfleet.workers.planning import anyangle, warm_up\n"
        "warm_up.compile_legs()\n"
        "types = warm_up.piece_types()\n"
        "names = warm_up.PIECES\n"
        "print(json.dumps({n: [str(s) for s in getattr(anyangle, n).signatures]"
        " + [str(types[n])] for n in names}))\n"
    )
    r = _python(code, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    assert r.returncode == 0, r.stderr
    seen = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(seen) == {"_clear", "_segment_time", "_polyline", "_start", "_refine"}
    for name, (called, given) in seen.items():
        assert called == given, name


@pytest.mark.parametrize("helper", ["fork", "interpreter"])
def test_two_processes_fill_an_empty_cache_that_a_solve_then_only_loads(
    tmp_path: Path, helper: str
) -> None:
    """The two-process warm-up from an empty cache (the helper forced on, whatever the
    load; forked, or a fresh interpreter as where a thread runs), then a fresh solve on that
    cache: every kernel loads, none compiles. About 10 s each: a whole compile."""
    cache = str(tmp_path / "cache")
    code = (
        "import json\n"
        "from driftfleet.workers.planning import warm_up\n"
        "from driftfleet.workers.pipeline import kernels\n"
        "warm_up._idle_cores = lambda: 1.0\n"
        + ("warm_up._fork = lambda extra: None\n" if helper == "interpreter" else "")
        + "print(json.dumps(kernels.warm_up()))\n"
    )
    r = _python(code, NUMBA_CACHE_DIR=cache)
    assert r.returncode == 0, r.stderr
    assert set(json.loads(r.stdout.strip().splitlines()[-1]).values()) == {"compiled"}
    misses, _, cached = _fresh_solve(tmp_path, NUMBA_CACHE_DIR=cache)
    assert not any(misses.values()), misses
    assert cached


def test_the_helper_is_forked_only_while_no_other_thread_runs() -> None:
    import threading

    done = threading.Event()
    other = threading.Thread(target=done.wait)
    other.start()
    try:
        assert warm_up._fork(None) is None  # a thread could hold a lock the child needs
    finally:
        done.set()
        other.join()


def test_each_process_waits_for_a_piece_only_while_the_other_runs(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(warm_up, "in_cache", lambda *ks: False)
    assert warm_up._await(warm_up.HERE, lambda: False) is False  # the other process ended
    monkeypatch.setattr(warm_up, "AWAIT_S", 0.05)
    assert warm_up._await(warm_up.HERE, lambda: True) is False  # it took too long
    ticks = iter([False, False, True])
    monkeypatch.setattr(warm_up, "in_cache", lambda *ks: next(ticks))
    monkeypatch.setattr(warm_up, "AWAIT_S", 10.0)
    assert warm_up._await(warm_up.HERE, lambda: True) is True


def test_kernels_load_from_the_cache_without_numbas_whole_target_context() -> None:
    warm_up.warm_up()
    code = (
        "import json, sys, numpy as np\n"
        "from driftfleet.workers.planning import warm_up, anyangle\n"
        "report = warm_up.warm_up()\n"
        "planner = warm_up._planner()\n"
        "from driftfleet.workers.planning import target_fields\n"
        "f = target_fields(planner, np.array([[5.0, 5.0]]))\n"
        "from numba.core.registry import cpu_target\n"
        "print(json.dumps([report, len(cpu_target.target_context._registries),"
        " float(np.isfinite(f.times).sum())]))\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    report, registries, finite = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(report.values()) == {"loaded"}
    assert registries == 0  # numba's refresh installs every lowering registry
    assert finite > 0


def test_the_helper_starts_only_for_an_empty_cache_and_an_idle_core(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    warm_up.warm_up()
    assert warm_up._start_helper(fork=False) is None  # cached: nothing to compile
    monkeypatch.setattr(warm_up, "in_cache", lambda *ks: False)
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(warm_up, "IDLE_SAMPLE_S", 0.0)
    # The CPUs watched (idle, total jiffies before and after): the other core busy, then idle.
    samples = iter([(0.0, 0.0), (110.0, 200.0), (0.0, 0.0), (196.0, 200.0)])
    monkeypatch.setattr(warm_up, "_cpu_times", lambda: next(samples))
    assert warm_up._start_helper(fork=False) is None  # another process keeps the second core busy
    monkeypatch.setattr(jit.numba.config, "CACHE_DIR", str(tmp_path / "cache"))
    started: list[list[str]] = []

    class Started:
        def __init__(self, args: list[str], **kwargs: object) -> None:
            started.append(args)
            assert kwargs["env"]["NUMBA_CACHE_DIR"] == str(tmp_path / "cache")  # type: ignore[index]

    monkeypatch.setattr(warm_up.subprocess, "Popen", Started)
    assert warm_up._start_helper(fork=False) is not None  # both cores idle while it watched
    assert "helper_part()" in started[0][-1]
    # Without /proc/stat: the load average (which lags by a minute) decides.
    monkeypatch.setattr(warm_up, "_cpu_times", lambda: None)
    monkeypatch.setattr(os, "getloadavg", lambda: (1.5, 1.5, 1.5))
    assert warm_up._start_helper(fork=False) is None
    monkeypatch.setattr(os, "getloadavg", lambda: (0.2, 0.2, 0.2))
    assert warm_up._start_helper(fork=False) is not None
    from driftfleet.workers.assignment import rooted_flow

    assert warm_up._start_helper(rooted_flow.warm, fork=False) is not None
    assert "rooted_flow import warm as x; helper_part(x)" in started[-1][-1]


def test_idle_cores_are_watched_on_this_machine() -> None:
    """On Linux the CPUs' own counters are read: idle within the jiffies counted."""
    idle, total = warm_up._cpu_times() or (0.0, 1.0)
    assert 0.0 <= idle <= total
    assert -1.0 <= warm_up._idle_cores() <= (os.cpu_count() or 1) - 1.0 + 1e-9


def test_the_sdk_package_loads_each_part_on_first_use() -> None:
    code = (
        "import json, sys\n"
        "import driftfleet_client as sdk\n"
        "seen = [sdk.ALGORITHMS == ('dtaa', 'ga', 'greedy', 'exact', 'hgs'),"
        " 'pydantic' in sys.modules]\n"
        "seen += [sdk.models.Summary is sdk.Summary, 'httpx' in sys.modules]\n"
        "seen += [sdk.DriftFleetClient.__name__, 'httpx' in sys.modules]\n"
        "print(json.dumps(seen))\n"
    )
    r = _python(code)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.strip().splitlines()[-1]) == [
        True,
        False,
        True,
        False,
        "DriftFleetClient",
        True,
    ]
