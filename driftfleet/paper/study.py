"""Rerun Section 7 of the paper: ``driftfleet bench paper --out DIR``.

For every size ``n`` (targets; always 10 vehicles), heterogeneity ``|A|`` and scenario index,
the scenario of :func:`driftfleet.paper.scenarios.paper_scenario` ``(n, |A|, index, seed)`` is
path-planned once (the *cost-matrix time*: stencil graph plus every target's time-to-go field)
and every algorithm then solves the same assignment :class:`~workers.assignment.Problem`; its
time is :attr:`Solution.runtime_s`, the assignment alone, as in the paper's Table 2.

Settings (see ``docs/paper.md``): fully connected radio network (``communication_range=None``,
the paper assumes a connected network, on which DTAA equals its centralised form); cell 10 m,
8-neighbour stencil (the paper's Fig. 1); GA at the paper's settings (population
``3 (|T_q| + |R_q|)``, 350 generations, crossover 0.9, mutation 0.1); PyVRP ``hgs`` with a
total time limit per scenario (``--hgs-time-limit``, default 1 s) shared among the
sub-problems in proportion to their size; ``exact`` only when requested and only where every
sub-problem is small enough (otherwise its rows say ``n/a``). The algorithm seed (GA, PyVRP)
is derived from ``(seed, n, |A|, index)``, so results do not depend on ``--jobs``, except
through PyVRP's wall-clock limit.

Outputs in ``--out``: ``runs.csv`` (one row per scenario and algorithm), ``summary.csv`` and
``summary.json`` (per ``n, |A|, algorithm``), ``paper_tables.md`` (ours next to the paper's
Tables 1 and 2), ``q_n{n}.png`` (Figs 6-8) and ``times.png``.

``driftfleet bench paper --help`` lists the options (``add_arguments`` defines them once, for
the CLI and for ``python -m driftfleet.paper.study``).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from driftfleet.paper import report
from driftfleet.paper.scenarios import DEFAULT_SEED, paper_scenario
from driftfleet.paper.summary import RUN_COLUMNS, summarise

DEFAULT_ALGORITHMS = ("dtaa", "ga", "greedy", "hgs")
DEFAULT_HGS_TIME_LIMIT = 1.0
NOT_AVAILABLE = "n/a"


@dataclass(frozen=True)
class Settings:
    """One study: which scenarios, which algorithms, and the algorithms' budgets.

    Raises
    ------
    ValueError
        For an empty or out-of-range choice.
    """

    scenarios: int = 50
    sizes: tuple[int, ...] = (50, 70, 90)
    heterogeneity: tuple[int, ...] = (1, 3, 5, 7, 10)
    algorithms: tuple[str, ...] = DEFAULT_ALGORITHMS
    seed: int = DEFAULT_SEED
    jobs: int = 1
    cell_size: float = 10.0
    stencil: int = 8
    communication_range: float | None = None
    ga_generations: int | None = None
    hgs_time_limit: float = DEFAULT_HGS_TIME_LIMIT
    quiet: bool = False
    options: dict[str, dict[str, Any]] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        from driftfleet.workers.assignment import ALGORITHMS

        if self.scenarios < 1 or not self.sizes or not self.heterogeneity:
            raise ValueError("need at least one scenario, size and heterogeneity")
        if self.jobs < 1:
            raise ValueError("--jobs must be at least 1")
        unknown = sorted(set(self.algorithms) - set(ALGORITHMS))
        if unknown or not self.algorithms:
            raise ValueError(f"unknown algorithms {unknown}; choose from {', '.join(ALGORITHMS)}")
        ga = {} if self.ga_generations is None else {"generations": self.ga_generations}
        object.__setattr__(self, "options", {"ga": ga, "hgs": {"time_limit": self.hgs_time_limit}})

    def keys(self) -> list[tuple[int, int, int]]:
        """Every ``(n, |A|, index)`` of the study, in output order."""
        return [
            (n, a, i) for n in self.sizes for a in self.heterogeneity for i in range(self.scenarios)
        ]


def algorithm_seed(seed: int, n: int, heterogeneity: int, index: int) -> int:
    """The GA / PyVRP seed of one scenario: a 31-bit draw from ``SeedSequence`` of the key."""
    state = np.random.SeedSequence([seed, n, heterogeneity, index]).generate_state(1)
    return int(state[0] >> 1)


def run_scenario(key: tuple[int, int, int], settings: Settings) -> list[dict[str, Any]]:
    """Plan one scenario once and solve it with every algorithm; one row per algorithm.

    A failed algorithm (e.g. ``exact`` on a sub-problem above its size limit) gives a row
    whose numbers are NaN and whose ``status`` carries the reason.
    """
    from driftfleet.schemas.scenario import Scenario
    from driftfleet.workers import planning
    from driftfleet.workers.assignment import solve
    from driftfleet.workers.errors import MissionError
    from driftfleet.workers.pipeline import mission_of
    from driftfleet.workers.pipeline.problem import problem_of

    n, a, index = key
    scenario = Scenario.model_validate(
        paper_scenario(
            n,
            a,
            index,
            settings.seed,
            settings.cell_size,
            settings.stencil,
            settings.communication_range,
        )
    )
    started = time.perf_counter()
    mission = mission_of(scenario)
    assert mission.spec is not None
    matrix = planning.cost_matrix(
        mission.spec, mission.targets, mission.vehicles, [v.speed for v in scenario.vehicles]
    )
    cost_matrix_s = time.perf_counter() - started
    problem = problem_of(mission, matrix.times)
    seed = algorithm_seed(settings.seed, n, a, index)
    rows = []
    for algorithm in settings.algorithms:
        row: dict[str, Any] = {
            "n": n,
            "heterogeneity": a,
            "index": index,
            "algorithm": algorithm,
            "cost_matrix_s": cost_matrix_s,
            "seed": seed,
            "status": "ok",
        }
        try:
            s = solve(problem, algorithm, seed=seed, options=settings.options.get(algorithm))
        except MissionError as exc:
            nan = math.nan
            row.update(
                objective=nan,
                lower_bound=nan,
                paper_lower_bound=nan,
                q=nan,
                paper_q=nan,
                time_s=nan,
                status=f"{NOT_AVAILABLE}: {exc.message}",
            )
        else:
            row.update(
                objective=s.objective,
                lower_bound=s.lower_bound,
                paper_lower_bound=s.paper_lower_bound,
                q=s.q,
                paper_q=s.paper_q,
                time_s=s.runtime_s,
            )
        rows.append({c: row[c] for c in RUN_COLUMNS})
    return rows


def run(settings: Settings) -> list[dict[str, Any]]:
    """Every row of the study, sorted by ``(n, |A|, index)`` and the order of algorithms."""
    from tqdm import tqdm

    keys = settings.keys()
    by_key: dict[tuple[int, int, int], list[dict[str, Any]]] = {}
    bar = tqdm(
        total=len(keys),
        unit="scenario",
        disable=settings.quiet,
        file=sys.stderr,
        desc="paper study",
        dynamic_ncols=True,
    )
    with bar:
        if settings.jobs == 1:
            for key in keys:
                by_key[key] = run_scenario(key, settings)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=settings.jobs) as pool:
                futures = {pool.submit(run_scenario, key, settings): key for key in keys}
                for future in as_completed(futures):
                    by_key[futures[future]] = future.result()
                    bar.update()
    return [row for key in keys for row in by_key[key]]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, Any]:
    """Where the study ran, for comparing times with the paper's."""
    return {
        "platform": platform.platform(),
        "processor": _cpu_model(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def settings_from(args: argparse.Namespace) -> Settings:
    """Settings from the parsed options of :func:`add_arguments`."""

    def ints(text: str) -> tuple[int, ...]:
        return tuple(int(x) for x in str(text).split(",") if x.strip())

    return Settings(
        scenarios=args.scenarios,
        sizes=ints(args.sizes),
        heterogeneity=ints(args.heterogeneity),
        algorithms=tuple(x.strip() for x in args.algorithms.split(",") if x.strip()),
        seed=args.seed,
        jobs=args.jobs,
        cell_size=args.cell_size,
        stencil=args.stencil,
        communication_range=args.communication_range,
        ga_generations=args.ga_generations,
        hgs_time_limit=args.hgs_time_limit,
        quiet=args.quiet,
    )


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The study's options, on the CLI's ``bench paper`` parser or on a parser of its own."""
    p.add_argument("--out", required=True)
    p.add_argument("--scenarios", type=int, default=50)
    p.add_argument("--sizes", default="50,70,90")
    p.add_argument("--heterogeneity", default="1,3,5,7,10")
    p.add_argument("--algorithms", default=",".join(DEFAULT_ALGORITHMS))
    p.add_argument("--seed", type=int, default=DEFAULT_SEED)
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--cell-size", type=float, default=10.0)
    p.add_argument("--stencil", type=int, default=8, choices=(8, 16, 32))
    p.add_argument("--quiet", "-q", action="store_true")
    p.add_argument(
        "--ga-generations", type=int, default=None, help="GA generations (default: the paper's 350)"
    )
    p.add_argument(
        "--hgs-time-limit",
        type=float,
        default=DEFAULT_HGS_TIME_LIMIT,
        help="PyVRP seconds per scenario, shared among sub-problems",
    )
    p.add_argument(
        "--communication-range",
        type=float,
        default=None,
        help="metres (default: fully connected, as the paper assumes)",
    )
    return p


def build_parser() -> argparse.ArgumentParser:
    return add_arguments(
        argparse.ArgumentParser(
            prog="python -m driftfleet.paper.study",
            description=__doc__,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
    )


def main(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """Run the study and write every table and figure into ``args.out``; 0 on success.

    Parameters
    ----------
    args : argparse.Namespace or list of str, optional
        The CLI's parsed ``bench paper`` options, or argv for :func:`build_parser`.
    """
    if not isinstance(args, argparse.Namespace):
        args = build_parser().parse_args(None if args is None else list(args))
    try:
        settings = settings_from(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    rows = run(settings)
    wall_s = time.perf_counter() - started
    summary = summarise(rows)
    meta = {
        "settings": {k: v for k, v in asdict(settings).items() if k != "options"},
        "options": settings.options,
        "machine": machine(),
        "wall_s": wall_s,
        "command": " ".join(sys.argv),
    }
    written = report.write_all(out, rows, summary, meta)
    failed = sum(r["status"] != "ok" for r in rows)
    if not settings.quiet:
        print(
            f"{len(rows)} runs ({failed} n/a) in {wall_s:.0f} s; wrote "
            + ", ".join(p.name for p in written)
            + f" to {out}",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
