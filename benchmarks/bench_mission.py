"""Mission-constraints benchmark: feasibility, objective and q per algorithm, and the
makespan / total-time trade-off, on the paper's scenarios (driftfleet.paper.scenarios).

Each scenario is path-planned once (10 m cells, 8 directions, as in the paper study). Every
target gets a 120 s service time. The *unconstrained* reference is HGS minimising the total
time with that service and no endurance; its longest route is ``L``. Then every vehicle gets
an endurance of ``0.6 L`` and every algorithm runs with both objectives. A run is *feasible*
when the algorithm returns routes (they always meet the endurances, checked by
``check_routes``); otherwise it reports ``infeasible`` (or ``refused`` for ga). On the small
instances (12 targets) ``exact`` gives the optimum, so ``hgs / exact`` shows how good the
PyVRP model and its makespan bisection are.

Run: ``python -m benchmarks.bench_mission [--scenarios N] [--time-limit S]``; writes
``benchmarks/results/mission.md``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import planning
from driftfleet.workers.assignment import Problem, check_routes, solve
from driftfleet.workers.assignment.problem import Objective
from driftfleet.workers.errors import InfeasibleError, MissionError
from driftfleet.workers.pipeline import mission_of
from driftfleet.workers.pipeline.problem import problem_of

from driftfleet.paper.scenarios import paper_scenario

RESULTS = Path(__file__).resolve().parent / "results" / "mission.md"
SERVICE_S = 120.0
ENDURANCE_SHARE = 0.6
GROUPS = ((12, 1), (50, 1), (90, 1), (50, 3))
"""(targets, |A|) of the scenario groups; exact runs where a capability has <= 12 targets."""
ALGORITHMS = ("exact", "hgs", "dtaa", "greedy", "ga")
OBJECTIVES: tuple[Objective, ...] = ("total_time", "makespan")


def paper_problem(n: int, heterogeneity: int, index: int) -> Problem:
    """The paper's scenario ``(n, |A|, index)`` planned, as an unconstrained Problem."""
    scenario = Scenario.model_validate(paper_scenario(n, heterogeneity, index))
    mission = mission_of(scenario)
    assert mission.spec is not None
    matrix = planning.cost_matrix(
        mission.spec, mission.targets, mission.vehicles, [v.speed for v in scenario.vehicles]
    )
    return problem_of(mission, matrix.times)


def run_one(problem: Problem, algorithm: str, options: dict[str, Any]) -> dict[str, Any]:
    """One solve: status, both objectives, q and time (NaN when not feasible)."""
    nan = math.nan
    row: dict[str, Any] = {
        "status": "ok",
        "objective": nan,
        "q": nan,
        "total_time": nan,
        "makespan": nan,
        "time_s": nan,
    }
    started = time.perf_counter()
    try:
        s = solve(problem, algorithm, seed=0, options=options)
    except InfeasibleError as exc:
        row["status"] = "proven infeasible" if exc.proven else "infeasible"
        return row
    except MissionError as exc:
        row["status"] = "refused" if "does not support" in exc.message else "n/a"
        return row
    check_routes(problem, s.routes)
    row.update(
        objective=s.objective,
        q=s.q,
        total_time=s.total_time,
        makespan=s.makespan,
        time_s=time.perf_counter() - started,
    )
    return row


def run(scenarios: int, time_limit: float) -> list[dict[str, Any]]:
    """Every group, scenario, objective and algorithm; one row each."""
    hgs = {"time_limit": time_limit}
    rows = []
    for n, a in GROUPS:
        for index in range(scenarios):
            base = paper_problem(n, a, index)
            served = replace(base, service=np.full(base.n_targets, SERVICE_S))
            free = solve(served, "hgs", options=hgs)
            endurance = ENDURANCE_SHARE * free.makespan
            for objective in OBJECTIVES:
                problem = replace(
                    served, objective=objective, endurance=np.full(base.n_vehicles, endurance)
                )
                for algorithm in ALGORITHMS:
                    if algorithm == "exact" and n > 12:
                        continue
                    row = run_one(problem, algorithm, hgs if algorithm == "hgs" else {})
                    row.update(
                        group=f"n{n} \\|A\\|={a}",
                        index=index,
                        objective_kind=objective,
                        algorithm=algorithm,
                        free_total=free.total_time,
                        free_makespan=free.makespan,
                    )
                    rows.append(row)
            print(f"n{n} A={a} #{index}: L = {free.makespan:.0f} s", flush=True)
    return rows


def _mean(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _fmt(x: float, digits: int = 0) -> str:
    return "-" if not math.isfinite(x) else f"{x:,.{digits}f}"


def tables(rows: list[dict[str, Any]]) -> str:
    """The per-algorithm table and the trade-off table, as Markdown."""
    out = [
        "| instances | objective | algorithm | feasible | proven infeasible | objective (s) | q "
        "| total time (s) | makespan (s) | time (s) | objective / hgs |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    groups = list(dict.fromkeys(r["group"] for r in rows))
    hgs_value = {
        (r["group"], r["index"], r["objective_kind"]): r["objective"]
        for r in rows
        if r["algorithm"] == "hgs"
    }
    for g in groups:
        for objective in OBJECTIVES:
            for algorithm in ALGORITHMS:
                mine = [
                    r
                    for r in rows
                    if r["group"] == g
                    and r["algorithm"] == algorithm
                    and r["objective_kind"] == objective
                ]
                if not mine:
                    continue
                ok = [r for r in mine if r["status"] == "ok"]
                refused = all(r["status"] == "refused" for r in mine)
                rel = _mean([r["objective"] / hgs_value[(g, r["index"], objective)] for r in ok])
                out.append(
                    f"| {g} | {objective} | {algorithm} | "
                    f"{'refused' if refused else f'{len(ok)}/{len(mine)}'} | "
                    f"{sum(r['status'] == 'proven infeasible' for r in mine)} | "
                    f"{_fmt(_mean([r['objective'] for r in ok]))} | "
                    f"{_fmt(_mean([r['q'] for r in ok]), 3)} | "
                    f"{_fmt(_mean([r['total_time'] for r in ok]))} | "
                    f"{_fmt(_mean([r['makespan'] for r in ok]))} | "
                    f"{_fmt(_mean([r['time_s'] for r in ok]), 3)} | {_fmt(rel, 4)} |"
                )
    out += [
        "",
        "Trade-off (hgs, scenarios where both objectives were feasible; *free* = no endurance):",
        "",
        "| instances | free total (s) | free makespan (s) | min total: total / makespan (s) "
        "| min makespan: total / makespan (s) | makespan saved | total time paid |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for g in groups:
        pairs = []
        for index in sorted({r["index"] for r in rows if r["group"] == g}):
            by = {
                r["objective_kind"]: r
                for r in rows
                if r["group"] == g
                and r["index"] == index
                and r["algorithm"] == "hgs"
                and r["status"] == "ok"
            }
            if len(by) == 2:
                pairs.append(by)
        if not pairs:
            out.append(f"| {g} | - | - | - | - | - | - |")
            continue

        def avg(kind: str, key: str, pairs: list[dict[str, Any]] = pairs) -> float:
            return _mean([p[kind][key] for p in pairs])

        saved = 1 - _mean([p["makespan"]["makespan"] / p["total_time"]["makespan"] for p in pairs])
        paid = (
            _mean([p["makespan"]["total_time"] / p["total_time"]["total_time"] for p in pairs]) - 1
        )
        out.append(
            f"| {g} ({len(pairs)}) | {_fmt(avg('total_time', 'free_total'))} "
            f"| {_fmt(avg('total_time', 'free_makespan'))} "
            f"| {_fmt(avg('total_time', 'total_time'))} / {_fmt(avg('total_time', 'makespan'))} "
            f"| {_fmt(avg('makespan', 'total_time'))} / {_fmt(avg('makespan', 'makespan'))} "
            f"| {_fmt(100 * saved, 1)} % | {_fmt(100 * paid, 1)} % |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=3, help="scenarios per group")
    parser.add_argument("--time-limit", type=float, default=2.0, help="hgs seconds per run")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    rows = run(args.scenarios, args.time_limit)
    text = (
        f"# Mission constraints benchmark\n\n{args.scenarios} paper scenarios per group, "
        f"service {SERVICE_S:g} s per target, endurance {ENDURANCE_SHARE:.0%} of the "
        f"unconstrained longest route, hgs {args.time_limit:g} s per run; "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; "
        f"{time.perf_counter() - started:.0f} s in all.\n\n{tables(rows)}\n"
    )
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
