"""The ``driftfleet`` command: solve locally, serve the API, run a worker, submit to a service.

Heavy imports (numpy, the planner, FastAPI, RQ) happen inside the sub-commands that need them,
so ``driftfleet submit`` works with the SDK's dependencies alone.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from driftfleet_client.models import ALGORITHMS

EXIT_INVALID = 2
EXIT_FAILED = 3


def _load_request(path: str, algorithm: str, seed: int, options: list[str]) -> dict[str, Any]:
    """A scenario file (or a whole job request) plus the command-line choices."""
    text = sys.stdin.read() if path == "-" else Path(path).read_text()
    data = json.loads(text)
    scenario = data["scenario"] if "scenario" in data and "targets" not in data else data
    parsed: dict[str, Any] = {}
    for item in options:
        name, _, value = item.partition("=")
        parsed[name] = json.loads(value) if value else True
    return {"scenario": scenario, "algorithm": algorithm, "seed": seed, "options": parsed}


def _fmt(x: Any, digits: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}f}" if isinstance(x, float) else str(x)


def summary_table(fc: dict[str, Any]) -> str:
    """A readable summary of a FeatureCollection result."""
    s = fc["summary"]
    rt = s["runtime_s"]
    lines = [
        f"algorithm          {s['algorithm']} (seed {s['seed']})",
        f"objective          {_fmt(s['objective'])} s  (total travel time, eq. 2)",
        f"lower bound        {_fmt(s['lower_bound'])} s  (certified)   q = {_fmt(s['q'], 3)}",
        f"paper bound        {_fmt(s['paper_lower_bound'])} s  (extended Prim)   "
        f"paper q = {_fmt(s['paper_q'], 3)}",
        f"cost matrix        {_fmt(rt['cost_matrix'], 3)} s  (cache hit: {rt.get('cache_hit')}, "
        f"fields planned {rt.get('fields_computed', 0)}, reused {rt.get('fields_reused', 0)}, "
        f"planned again for legs {rt.get('fields_replanned', 0)})",
        f"assignment         {_fmt(rt['assignment'], 3)} s",
        "",
        f"{'vehicle':<12} {'capability':<11} {'targets':>7} {'time (s)':>10}  route",
    ]
    for feature in fc["features"]:
        p = feature["properties"]
        if p.get("role") in ("route", "idle_vehicle"):
            route = " ".join(p["targets"]) or "(idle)"
            lines.append(
                f"{p['vehicle']:<12} {p['capability']:<11} {len(p['targets']):>7} "
                f"{_fmt(p['travel_time']):>10}  {route}"
            )
    return "\n".join(lines)


def cmd_solve(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from driftfleet.workers.jobs import execute
    from driftfleet.workers.pipeline import Context

    request = _load_request(args.file, args.algorithm, args.seed, args.option or [])
    show = not args.quiet and sys.stderr.isatty()
    with tqdm(total=1.0, disable=not show, unit="job", bar_format="{l_bar}{bar}| {elapsed}") as bar:

        def progress(fraction: float) -> None:
            bar.n = round(fraction, 3)
            bar.refresh()

        outcome = execute(request, Context(progress=progress))
    if "error" in outcome:
        error = outcome["error"]
        path = ".".join(map(str, error.get("path", [])))
        print(f"error ({error['code']}) at {path or '-'}: {error['message']}", file=sys.stderr)
        return EXIT_INVALID
    fc = outcome["result"]
    if args.out:
        Path(args.out).write_text(json.dumps(fc, allow_nan=False))
    if args.json:
        print(json.dumps(fc["summary"], indent=2, allow_nan=False))
    else:
        print(summary_table(fc))
        if args.out:
            print(f"\nroutes written to {args.out}")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from driftfleet.service.app import create_app

    uvicorn.run(create_app(), host=args.host, port=args.port, log_level=args.log_level)
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from redis import Redis
    from rq import Queue
    from rq.serializers import JSONSerializer

    from driftfleet.workers.rq_worker import PromptSimpleWorker, PromptWorker
    from driftfleet.workers.settings import get_worker_settings

    settings = get_worker_settings()
    if not settings.redis_url:
        print("driftfleet worker needs REDIS_URL (e.g. redis://127.0.0.1:6379/0)", file=sys.stderr)
        return EXIT_INVALID
    # Import the job code (numpy, scipy, PyVRP, the planner) once, before forking: each job's
    # work-horse then starts warm instead of paying ~0.5 s of imports.
    import driftfleet.workers.jobs  # noqa: F401
    import driftfleet.workers.pipeline  # noqa: F401

    connection = Redis.from_url(settings.redis_url)
    queue = Queue(args.queue or settings.queue_name, connection=connection,
                  serializer=JSONSerializer)
    worker_class = PromptSimpleWorker if args.simple else PromptWorker
    worker = worker_class([queue], connection=connection, serializer=JSONSerializer,
                          name=args.name)
    worker.work(burst=args.burst, with_scheduler=True, logging_level=args.log_level.upper())
    return 0


def cmd_submit(args: argparse.Namespace) -> int:
    from driftfleet_client import DriftFleetClient, DriftFleetError, JobFailedError

    request = _load_request(args.file, args.algorithm, args.seed, args.option or [])
    try:
        with DriftFleetClient(base_url=args.url, api_key=args.api_key) as client:
            fc = client.solve(request["scenario"], algorithm=args.algorithm, seed=args.seed,
                              options=request["options"], progress=not args.quiet,
                              timeout=args.timeout)
    except JobFailedError as exc:
        print(f"job failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except DriftFleetError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    data = fc.model_dump(mode="json")
    if args.out:
        Path(args.out).write_text(json.dumps(data, allow_nan=False))
    summary = json.dumps(data["summary"], indent=2, allow_nan=False)
    print(summary if args.json else summary_table(data))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from driftfleet.paper.study import main as paper_main

    return paper_main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="driftfleet", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    def add_request_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("file", help="scenario JSON file (or a job request), - for stdin")
        p.add_argument("--algorithm", "-a", choices=ALGORITHMS, default="dtaa")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--option", "-o", action="append", metavar="NAME=VALUE",
                       help="algorithm option, e.g. -o time_limit=5 (repeatable)")
        p.add_argument("--json", action="store_true", help="print the summary object")
        p.add_argument("--out", help="write the routes GeoJSON here")
        p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")

    p = sub.add_parser("solve", help="solve a scenario in-process (no Redis needed)")
    add_request_args(p)
    p.set_defaults(func=cmd_solve)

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

    p = sub.add_parser("submit", help="submit a scenario to a running service through the SDK")
    add_request_args(p)
    p.add_argument("--url", default="http://127.0.0.1:8000")
    p.add_argument("--api-key", default=None)
    p.add_argument("--timeout", type=float, default=None, help="seconds to wait for the result")
    p.set_defaults(func=cmd_submit)

    p = sub.add_parser("bench", help="benchmarks")
    bench = p.add_subparsers(dest="bench", required=True)
    paper = bench.add_parser("paper", help="rerun Section 7 of the paper")
    from driftfleet.paper.study import add_arguments

    add_arguments(paper)
    paper.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID


if __name__ == "__main__":
    raise SystemExit(main())
