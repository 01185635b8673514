"""The ``driftfleet`` command: solve locally, serve the API, run a worker, submit to a service.

Heavy imports (numpy, the planner, FastAPI, RQ) happen inside the sub-commands that need them,
so ``driftfleet submit`` works with the SDK's dependencies alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from driftfleet_client._names import (
    ALGORITHMS,
    API_KEY_ENV,
    BASE_URL_ENV,
    DEFAULT_BASE_URL,
    FIRMWARES,
    OBJECTIVES,
)

EXIT_INVALID = 2
EXIT_FAILED = 3


def _load_request(
    path: str, algorithm: str, seed: int, options: list[str], objective: str | None = None
) -> dict[str, Any]:
    """A scenario file (or a whole job request) plus the command-line choices; the objective
    is the flag's, else the job request's, else ``total_time``."""
    text = sys.stdin.read() if path == "-" else Path(path).read_text()
    data = json.loads(text)
    is_request = "scenario" in data and "targets" not in data
    scenario = data["scenario"] if is_request else data
    parsed: dict[str, Any] = {}
    for item in options:
        name, _, value = item.partition("=")
        parsed[name] = json.loads(value) if value else True
    chosen = objective or (data.get("objective") if is_request else None) or "total_time"
    return {
        "scenario": scenario,
        "algorithm": algorithm,
        "seed": seed,
        "options": parsed,
        "objective": chosen,
    }


def _fmt(x: Any, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def hms(seconds: Any) -> str:
    """Seconds as h:mm:ss (as the map shows times), "-" when there is no number."""
    if seconds is None or (isinstance(seconds, float) and not math.isfinite(seconds)):
        return "-"
    whole = round(float(seconds))
    sign = "-" if whole < 0 else ""
    hours, rest = divmod(abs(whole), 3600)
    minutes, secs = divmod(rest, 60)
    return f"{sign}{hours}:{minutes:02d}:{secs:02d}"


def _objective_label(summary: dict[str, Any]) -> str:
    if summary.get("objective_kind") == "makespan":
        return f"makespan; total time {hms(summary.get('total_time'))}"
    return f"total time, eq. 2 with service; makespan {hms(summary.get('makespan'))}"


def summary_table(fc: dict[str, Any]) -> str:
    """A readable summary of a FeatureCollection result."""
    s = fc["summary"]
    rt = s["runtime_s"]
    lines = [
        f"algorithm          {s['algorithm']} (seed {s['seed']})",
        f"objective          {hms(s['objective'])}  ({_fmt(s['objective'])} s; "
        f"{_objective_label(s)})",
        f"lower bound        {hms(s['lower_bound'])}  ({_fmt(s['lower_bound'])} s, certified"
        f"{', ' + s['bound_method'] if s.get('bound_method') else ''})   q = {_fmt(s['q'], 3)}"
        f"{'  (proven optimal)' if s.get('optimal') else ''}",
        f"paper bound        {hms(s['paper_lower_bound'])}  (extended Prim"
        f"{', of the total time' if s.get('objective_kind') == 'makespan' else ''})   "
        f"paper q = {_fmt(s['paper_q'], 3)}",
        f"cost matrix        {_fmt(rt['cost_matrix'], 3)} s  (cache hit: {rt.get('cache_hit')}, "
        f"fields planned {rt.get('fields_computed', 0)}, reused {rt.get('fields_reused', 0)}, "
        f"planned again for legs {rt.get('fields_replanned', 0)})",
        f"assignment         {_fmt(rt['assignment'], 3)} s",
        "",
    ]
    routes = [
        f["properties"]
        for f in fc["features"]
        if f["properties"].get("role") in ("route", "idle_vehicle")
    ]
    scheduled = any(p.get("waits") is not None for p in routes)  # a scheduled mission
    waits_head = f" {'waits':>9}" if scheduled else ""
    lines.append(
        f"{'vehicle':<12} {'capability':<11} {'targets':>7} {'time':>10}{waits_head}  route"
    )
    for p in routes:
        route = " ".join(p["targets"]) or "(idle)"
        waits = f" {hms(sum(p.get('waits') or [])):>9}" if scheduled else ""
        lines.append(
            f"{p['vehicle']:<12} {p['capability']:<11} {len(p['targets']):>7} "
            f"{hms(p['travel_time']):>10}{waits}  {route}"
        )
    if s.get("skipped"):
        lines.append(
            f"skipped            {' '.join(s['skipped'])}  (prizes lost "
            f"{hms(s.get('prizes_lost'))}, {_fmt(s.get('prizes_lost'))} s)"
        )
    if s.get("start_time"):
        lines.insert(2, f"start              {s['start_time']}")
    dataset = s.get("dataset")
    if dataset:
        times = dataset.get("time") or "-"
        if dataset.get("last_time"):  # read in time
            times = f"{times} to {dataset['last_time']}"
        lines.insert(
            2,
            f"currents           dataset {str(dataset.get('id'))[:12]}, time "
            f"{times}, depth {_fmt(dataset.get('depth'), 2)} m",
        )
    lines += [f"warning: {w}" for w in s.get("warnings") or []]
    return "\n".join(lines)


def _solve_locally(
    request: dict[str, Any],
    quiet: bool,
    currents: str | None = None,
    time: str | None = None,
    depth: float | None = None,
) -> dict[str, Any] | None:
    """The result of solving ``request`` in-process (a tqdm bar on a terminal), with the
    currents of a NetCDF file if given, or None after printing the error's code, field path
    and message."""
    # pydantic looks for plugins in every installed distribution's entry points (through
    # importlib.metadata) when it builds its first validator: about 0.05 s; this command has
    # none to run. Set PYDANTIC_DISABLE_PLUGINS yourself (e.g. to "") to keep them.
    os.environ.setdefault("PYDANTIC_DISABLE_PLUGINS", "__all__")
    from driftfleet.inprocess import solve
    from driftfleet.workers.errors import MissionError
    from driftfleet.workers.pipeline.context import COST_MATRIX_SHARE

    show = not quiet and sys.stderr.isatty()
    with _progress_bar(show) as bar:
        in_time = _in_time(request["scenario"])
        if _needs_kernels(request["scenario"]) or in_time:
            from driftfleet.workers.pipeline import kernels

            # Say what the first run waits for: numba compiles the planner once (then it is
            # loaded from the cache in about a second).
            bar.set_description(
                "loading the planner"
                if kernels.cached(in_time)
                else f"compiling the planner (first run only, about {25 if in_time else 6} s)"
            )
            kernels.warm_up(time=in_time)

        def progress(fraction: float) -> None:
            bar.set_description(
                "planning paths" if fraction < COST_MATRIX_SHARE else "assigning", refresh=False
            )
            bar.n = round(fraction, 3)
            bar.refresh()

        try:
            return solve(
                request["scenario"],
                request["algorithm"],
                request["seed"],
                request["options"],
                objective=request["objective"],
                progress=progress,
                currents=currents,
                time=time,
                depth=depth,
            ).model_dump(mode="json")
        except MissionError as exc:
            path = "--currents" if exc.path == ("currents",) else ".".join(map(str, exc.path))
            print(f"error ({exc.code}) at {path or '-'}: {exc.message}", file=sys.stderr)
            return None


class _NoBar:
    """What `_solve_locally` calls on a progress bar, doing nothing (no terminal, --quiet)."""

    n = 0.0

    def __enter__(self) -> _NoBar:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def set_description(self, desc: str, refresh: bool = True) -> None:
        return None

    def refresh(self) -> None:
        return None


def _progress_bar(show: bool) -> Any:
    """A tqdm bar on the terminal, else `_NoBar` (tqdm's import costs about 0.1 s)."""
    if not show:
        return _NoBar()
    from tqdm import tqdm

    # No monitor thread (it watches iterating bars; this one is set by hand): with one
    # thread, the kernels' first compile can fork its helper process (`planning.warm_up`).
    tqdm.monitor_interval = 0
    return tqdm(total=1.0, unit="job", bar_format="{l_bar}{bar}| {elapsed}")


LOCAL_GEOJSON_WARNING = (
    "warning: {out} holds local metres (the scenario has no origin), but GIS tools (QGIS, "
    "geopandas, web maps) read every .geojson as WGS 84 longitude/latitude and will place it "
    'off the globe; give the scenario "origin": [lon, lat] to write WGS 84'
)


def write_geojson(fc: dict[str, Any], out: str) -> None:
    """Write a result as GeoJSON, warning on stderr when a ``.geojson`` file would hold local
    metres (RFC 7946 readers assume WGS 84)."""
    Path(out).write_text(json.dumps(fc, allow_nan=False))
    crs = fc.get("summary", {}).get("crs", "local")
    if crs != "EPSG:4326" and out.lower().endswith((".geojson", ".geo.json")):
        print(LOCAL_GEOJSON_WARNING.format(out=out), file=sys.stderr)


def _in_time(scenario: Any) -> bool:
    """Whether ``scenario``'s current changes in time as written (``field.times``): then its
    planning runs the time kernels, with either planner. (A dataset's times are known only
    once it is read: its first run compiles them while planning.)"""
    field = scenario.get("field") if isinstance(scenario, dict) else None
    given = isinstance(scenario, dict) and scenario.get("cost_matrix") is not None
    return isinstance(field, dict) and field.get("times") is not None and not given


def _needs_kernels(scenario: Any) -> bool:
    """Whether solving ``scenario`` runs the any-angle planner's numba kernels (not for a
    given cost matrix or the stencil planner)."""
    if not isinstance(scenario, dict) or scenario.get("cost_matrix") is not None:
        return False
    grid = scenario.get("grid")
    return not (isinstance(grid, dict) and grid.get("planner") == "stencil")


def cmd_warm_up(args: argparse.Namespace) -> int:
    import time

    from driftfleet.workers import jit
    from driftfleet.workers.pipeline import kernels

    started = time.perf_counter()
    report = kernels.warm_up(time=True)
    seconds = time.perf_counter() - started
    for name, how in report.items():
        print(f"{name:<12} {how}")
    chosen = getattr(jit.numba.config, "CACHE_DIR", "")
    where = chosen or "(memory only: no writable cache directory)"
    print(f"kernels ready in {seconds:.1f} s; numba cache: {where}")
    return 0


def write_output(fc: dict[str, Any], out: str, fmt: str, firmware: str = "ardupilot") -> list[str]:
    """Write the result as GeoJSON, GPX (one file) or QGroundControl plans (one
    ``OUT/<vehicle>.plan`` per routed vehicle, for ``firmware``); the paths written."""
    from driftfleet.workers.outputs import exports

    if fmt == "geojson":
        write_geojson(fc, out)
        return [out]
    if fmt == "gpx":
        Path(out).write_text(exports.gpx(fc))
        return [out]
    folder = Path(out)
    # Check every plan before creating the folder: a local result writes nothing.
    plans = {v: exports.qgc_plan(fc, v, firmware) for v in exports.routed_vehicles(fc)}
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for vehicle, plan in plans.items():
        path = folder / f"{vehicle}.plan"
        path.write_text(json.dumps(plan, indent=1))
        written.append(str(path))
    return written


def cmd_solve(args: argparse.Namespace) -> int:
    request = _load_request(args.file, args.algorithm, args.seed, args.option or [], args.objective)
    fc = _solve_locally(request, args.quiet, args.currents, args.time, args.depth)
    if fc is None:
        return EXIT_INVALID
    written: list[str] = []
    if args.out:
        from driftfleet.workers.outputs.exports import ExportError

        try:
            written = write_output(fc, args.out, args.format, args.firmware)
        except ExportError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_INVALID
    if args.json:
        print(json.dumps(fc["summary"], indent=2, allow_nan=False))
    else:
        print(summary_table(fc))
        if written:
            print(f"\nroutes written to {', '.join(written)}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from driftfleet.plot import PlotTimeError, at_seconds, draw
    from driftfleet.workers.outputs.map_layers import map_layers

    request = _load_request(args.file, args.algorithm, args.seed, args.option or [], args.objective)
    at = None
    if args.at is not None:
        try:
            at = at_seconds(args.at, request["scenario"].get("start_time"))
        except PlotTimeError as exc:
            print(f"error ({exc.code}) at --at: {exc.message}", file=sys.stderr)
            return EXIT_INVALID
    store = None
    if args.currents:
        # The map draws the file's currents and land, as the planner read them.
        from driftfleet.workers.errors import MissionError
        from driftfleet.workers.geo import datasets

        try:
            request["scenario"], store = datasets.with_currents(
                request["scenario"], Path(args.currents).read_bytes(), args.time, args.depth
            )
        except MissionError as exc:
            print(f"error ({exc.code}) at --currents: {exc.message}", file=sys.stderr)
            return EXIT_INVALID
    if args.result:
        fc = json.loads(Path(args.result).read_text())
    else:
        fc = _solve_locally(request, args.quiet, args.currents, args.time, args.depth)
        if fc is None:
            return EXIT_INVALID
    out = draw(
        map_layers(request["scenario"], fc, store, at=at),
        args.out,
        size_px=(args.width, args.height),
        dpi=args.dpi,
    )
    print(f"map written to {out} ({args.width} x {args.height} px)")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import gc

    import uvicorn

    from driftfleet.service.accepts import fair_accept_loop
    from driftfleet.service.app import create_app, served
    from driftfleet.service.connections import guarded_protocol, raise_descriptor_limit
    from driftfleet.service.settings import get_settings

    settings = get_settings()
    # Room for the connection cap plus the process's own files (Redis, readers, logs).
    raise_descriptor_limit(settings.max_connections + 256)
    app = create_app(settings)
    # The app's objects (modules, schemas, routes) live as long as the process: out of the
    # collector's view, a full collection scans only what requests made (a burst of 2,000
    # connections set one off: 207 ms of the event loop before, ~50 ms frozen).
    gc.collect()
    gc.freeze()
    # Slow or idle clients cannot hold connections or starve others: deadlines for headers,
    # bodies and keep-alive, a minimum body rate, caps on open connections, and connections
    # set up round-robin by address (docs/operating.md). The listen backlog holds a burst as
    # large as the cap (the kernel trims it to net.core.somaxconn): a full backlog drops
    # connection attempts, which clients retry only a second later.
    uvicorn.run(
        served(app),
        host=args.host,
        port=args.port,
        log_level=args.log_level,
        loop=fair_accept_loop(  # type: ignore[arg-type]
            settings.headers_timeout_s,
            settings.max_connections,
            settings.accept_rate_per_client,
            settings.max_connections_per_client,
        ),
        backlog=settings.max_connections,
        http=guarded_protocol(
            settings.headers_timeout_s,
            settings.body_timeout_s,
            settings.max_connections,
            settings.max_connections_per_client,
            settings.min_body_rate,
            settings.min_body_rate_grace_s,
        ),
        timeout_keep_alive=settings.keep_alive_s,
    )
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from redis import Redis
    from rq import Queue
    from rq.serializers import JSONSerializer

    from driftfleet.workers.runtime.rq_worker import PromptSimpleWorker, PromptWorker
    from driftfleet.workers.runtime.settings import get_worker_settings

    settings = get_worker_settings()
    if not settings.redis_url:
        print("driftfleet worker needs REDIS_URL (e.g. redis://127.0.0.1:6379/0)", file=sys.stderr)
        return EXIT_INVALID
    # Import the job code (numpy, scipy, PyVRP, the planner) and load the planner's compiled
    # kernels once, before forking: each job's work-horse then starts warm instead of paying
    # ~0.5 s of imports and ~1 s of kernel loading.
    import driftfleet.workers.pipeline
    import driftfleet.workers.runtime.jobs  # noqa: F401
    from driftfleet.workers.pipeline.kernels import warm_up
    from driftfleet.workers.planning.parallel import set_threads

    warm_up(time=True)  # the planner's kernels (in time too) and the bound's cut separation
    # One thread per job unless DRIFTFLEET_THREADS says otherwise: several workers on one
    # machine would otherwise fight over its cores (the fan-out shares a job among them).
    set_threads(settings.threads_or(1))

    connection = Redis.from_url(settings.redis_url)
    queue = Queue(
        args.queue or settings.queue_name, connection=connection, serializer=JSONSerializer
    )
    worker_class = PromptSimpleWorker if args.simple else PromptWorker
    worker = worker_class([queue], connection=connection, serializer=JSONSerializer, name=args.name)
    worker.work(burst=args.burst, with_scheduler=True, logging_level=args.log_level.upper())
    return 0


def cmd_submit(args: argparse.Namespace) -> int:
    from driftfleet_client import DriftFleetClient, DriftFleetError, JobFailedError

    request = _load_request(args.file, args.algorithm, args.seed, args.option or [], args.objective)
    try:
        with DriftFleetClient(base_url=args.url, api_key=args.api_key) as client:
            if args.currents:
                uploaded = client.upload_dataset(args.currents)
                request["scenario"] = with_dataset(
                    request["scenario"], uploaded.id, args.time, args.depth
                )
            fc = client.solve(
                request["scenario"],
                algorithm=args.algorithm,
                seed=args.seed,
                options=request["options"],
                objective=request["objective"],
                progress=not args.quiet,
                timeout=args.timeout,
            )
    except JobFailedError as exc:
        print(f"job failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except DriftFleetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    data = fc.model_dump(mode="json")
    if args.out:
        write_geojson(data, args.out)
    summary = json.dumps(data["summary"], indent=2, allow_nan=False)
    print(summary if args.json else summary_table(data))
    return 0


def with_dataset(
    scenario: dict[str, Any], dataset_id: str, time: str | None, depth: float | None
) -> dict[str, Any]:
    """``scenario`` with its field replaced by the uploaded dataset ``dataset_id`` (keeping a
    dataset field's other choices: variables, land), at ``time`` and ``depth`` if given."""
    old = scenario.get("field") or {}
    field = {
        k: old[k]
        for k in ("u", "v", "time", "depth", "land")
        if old.get("kind") == "dataset" and k in old
    }
    field.update(kind="dataset", id=dataset_id)
    if time is not None:
        field["time"] = time
    if depth is not None:
        field["depth"] = depth
    return {**scenario, "field": field}


def cmd_datasets_upload(args: argparse.Namespace) -> int:
    def upload(client: Any) -> None:
        for path in args.files:
            info = client.upload_dataset(path)
            if args.json:
                print(info.model_dump_json(indent=2))
            else:
                print(info.id)
                print(
                    f"  {path}: {info.u}/{info.v}, {info.shape[0]} x {info.shape[1]} nodes, lon "
                    f"{info.bounds[0]:g}..{info.bounds[2]:g}, lat {info.bounds[1]:g}.."
                    f"{info.bounds[3]:g}, {len(info.times)} times, {len(info.depths)} depths",
                    file=sys.stderr,
                )

    return _service(args, upload)


def cmd_datasets_show(args: argparse.Namespace) -> int:
    def show(client: Any) -> None:
        print(client.dataset(args.id).model_dump_json(indent=2))

    return _service(args, show)


def _service(args: argparse.Namespace, call: Any) -> int:
    """Run ``call(client)`` against the service; print its API errors like the server words
    them (``404 Not Found: job_not_found: no job 'x'``)."""
    from driftfleet_client import DriftFleetClient, DriftFleetError

    try:
        with DriftFleetClient(base_url=args.url, api_key=args.api_key) as client:
            call(client)
    except DriftFleetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    return 0


def jobs_table(jobs: list[Any]) -> str:
    """One line per job: id, status, progress, submission time, error code."""
    lines = [f"{'id':<32}  {'status':<9}  {'progress':>8}  {'submitted (UTC)':<19}  error"]
    for job in jobs:
        when = job.created_at.strftime("%Y-%m-%d %H:%M:%S") if job.created_at else "-"
        error = f"{job.error.code}: {job.error.message}" if job.error else ""
        lines.append(
            f"{job.id:<32}  {job.status.value:<9}  {job.progress:>8.0%}  {when:<19}  "
            f"{error}".rstrip()
        )
    return "\n".join(lines)


def cmd_jobs(args: argparse.Namespace) -> int:
    def show(client: Any) -> None:
        page = client.jobs(limit=args.limit, cursor=args.cursor)
        if args.json:
            print(page.model_dump_json(indent=2))
            return
        print(jobs_table(page.jobs))
        if page.next_cursor:
            print(f"\nolder jobs: driftfleet jobs --cursor {page.next_cursor}")

    return _service(args, show)


def cmd_cancel(args: argparse.Namespace) -> int:
    def cancel(client: Any) -> None:
        for job_id in args.ids:
            print(f"{job_id}  {client.cancel(job_id).status.value}")

    return _service(args, cancel)


def cmd_bench(args: argparse.Namespace) -> int:
    from driftfleet.paper.study import main as paper_main

    return paper_main(args)


def build_parser(with_bench: bool = True) -> argparse.ArgumentParser:
    """The command's parser; without ``with_bench`` the ``bench paper`` options are left out
    (so that other commands do not import the study)."""
    parser = argparse.ArgumentParser(prog="driftfleet", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def add_choices(p: argparse.ArgumentParser) -> None:
        p.add_argument("file", help="scenario JSON file (or a job request), - for stdin")
        p.add_argument("--algorithm", "-a", choices=ALGORITHMS, default="dtaa")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument(
            "--objective",
            choices=OBJECTIVES,
            default=None,
            help="what to minimise (default total_time)",
        )
        p.add_argument(
            "--option",
            "-o",
            action="append",
            metavar="NAME=VALUE",
            help="algorithm option, e.g. -o time_limit=5 (repeatable)",
        )
        p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")

    def add_request_args(p: argparse.ArgumentParser) -> None:
        add_choices(p)
        p.add_argument("--json", action="store_true", help="print the summary object")
        p.add_argument("--out", help="write the routes here (GeoJSON unless --format)")

    def add_currents_args(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--currents",
            metavar="FILE.nc",
            help="NetCDF currents (CMEMS, HYCOM, ...) replacing the scenario's field",
        )
        p.add_argument(
            "--time",
            help="ISO 8601 instant of the currents (nearest; default the first; refused "
            "beyond one time step outside the file), or 'varying': currents that change in "
            "time, every step of the file from the scenario's start_time on",
        )
        p.add_argument(
            "--depth",
            type=float,
            help="depth of the currents, m (nearest; default the shallowest)",
        )

    p = sub.add_parser("solve", help="solve a scenario in-process (no Redis needed)")
    add_request_args(p)
    add_currents_args(p)
    p.add_argument(
        "--format",
        choices=("geojson", "gpx", "qgc"),
        default="geojson",
        help="--out as GeoJSON, GPX 1.1, or QGroundControl plans (--out is then a "
        "folder receiving <vehicle>.plan)",
    )
    p.add_argument(
        "--firmware",
        choices=FIRMWARES,
        default="ardupilot",
        help="--format qgc: the autopilot the plans are for (default ardupilot)",
    )
    p.set_defaults(func=cmd_solve)

    p = sub.add_parser("plot", help="draw the routes over the field and obstacles as a PNG")
    add_choices(p)
    p.add_argument(
        "--result", help="draw this result GeoJSON (from solve --out) instead of solving first"
    )
    add_currents_args(p)
    p.add_argument("--out", required=True, help="the PNG to write")
    p.add_argument(
        "--at",
        metavar="T",
        help="draw the current at this time and a dot where each vehicle is then: seconds "
        "after the mission start, or an RFC 3339 instant when the scenario has a start_time "
        "(default: no dots; a current that changes in time is drawn at the mission start)",
    )
    p.add_argument("--width", type=int, default=1600, help="pixels (default 1600)")
    p.add_argument("--height", type=int, default=1200, help="pixels (default 1200)")
    p.add_argument("--dpi", type=int, default=200, help="dots per inch (default 200)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("serve", help="run the HTTP API (RQ if REDIS_URL is set, else embedded)")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, default=8000)
    p.add_argument("--log-level", default="info")
    p.set_defaults(func=cmd_serve)

    p = sub.add_parser("worker", help="run an RQ worker on REDIS_URL")
    p.add_argument("--queue", default=None)
    p.add_argument("--burst", action="store_true", help="exit when the queue is empty")
    p.add_argument("--simple", action="store_true", help="run jobs in this process (no fork)")
    p.add_argument("--name", default=None)
    p.add_argument("--log-level", default="info")
    p.set_defaults(func=cmd_worker)

    def add_service_args(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--url",
            default=None,
            help=f"the service (default: ${BASE_URL_ENV}, else {DEFAULT_BASE_URL})",
        )
        p.add_argument("--api-key", default=None, help=f"default: ${API_KEY_ENV}")

    p = sub.add_parser(
        "warm-up",
        help="compile every kernel a job can use (the planner's, in time too, and the "
        "bound's) into numba's cache ahead of the first job",
    )
    p.set_defaults(func=cmd_warm_up)

    p = sub.add_parser("submit", help="submit a scenario to a running service through the SDK")
    add_request_args(p)
    add_service_args(p)
    add_currents_args(p)
    p.add_argument("--timeout", type=float, default=None, help="seconds to wait for the result")
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("jobs", help="list your jobs on a service, newest first")
    add_service_args(p)
    p.add_argument("--limit", type=int, default=None, help="jobs per page (1-100, default 20)")
    p.add_argument("--cursor", default=None, help="next page: the cursor printed by the last")
    p.add_argument("--json", action="store_true", help="print the page as JSON")
    p.set_defaults(func=cmd_jobs)

    p = sub.add_parser("cancel", help="cancel queued or running jobs on a service")
    add_service_args(p)
    p.add_argument("ids", nargs="+", metavar="ID")
    p.set_defaults(func=cmd_cancel)

    p = sub.add_parser("datasets", help="current datasets on a service")
    datasets = p.add_subparsers(dest="datasets", required=True)
    d = datasets.add_parser("upload", help="upload NetCDF currents; prints each dataset's id")
    add_service_args(d)
    d.add_argument("files", nargs="+", metavar="FILE.nc")
    d.add_argument("--json", action="store_true", help="print the whole dataset object")
    d.set_defaults(func=cmd_datasets_upload)
    d = datasets.add_parser("show", help="what an uploaded dataset holds")
    add_service_args(d)
    d.add_argument("id")
    d.set_defaults(func=cmd_datasets_show)

    p = sub.add_parser("bench", help="benchmarks")
    bench = p.add_subparsers(dest="bench", required=True)
    paper = bench.add_parser("paper", help="rerun Section 7 of the paper")
    if with_bench:  # the study's module loads numpy and the paper's scenarios: only for it
        from driftfleet.paper.study import add_arguments

        add_arguments(paper)
    paper.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    words = sys.argv[1:] if argv is None else argv
    args = build_parser(with_bench="bench" in words[:1]).parse_args(argv)
    try:
        return int(args.func(args))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID


if __name__ == "__main__":
    raise SystemExit(main())
