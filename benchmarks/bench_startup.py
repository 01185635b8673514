"""The first run and start-up: cold and warm `driftfleet solve`, import time, warm-up.

    python -m benchmarks.bench_startup [--repeats 3] [--scenario examples/paper.json]

Each figure is a fresh process (``python -m driftfleet ...``), as a user runs it:

* *cold*: ``solve`` with an empty numba cache (a new temporary ``NUMBA_CACHE_DIR``): what the
  very first run costs, compilation included;
* *warm*: ``solve`` again on the filled cache; "outside" is its wall time minus the
  ``runtime_s`` of planning and assignment that the summary reports (start-up, imports,
  kernel loading, validation, output);
* *import*: ``python -c "import driftfleet.inprocess"`` (what ``solve`` imports before any
  work) and the bare interpreter, for scale;
* *warm-up*: ``driftfleet warm-up`` on the filled cache.

Cold and warm runs alternate with the other figures in one run, so the ratios (cold / warm,
outside / warm) compare like with like on a busy machine; minima are the least disturbed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(args: list[str], cache: str) -> tuple[float, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache}
    started = time.perf_counter()
    r = subprocess.run(
        [sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    return time.perf_counter() - started, r.stdout


def solve_seconds(scenario: str, cache: str) -> tuple[float, float]:
    """Wall seconds of one ``driftfleet solve`` and the part outside planning + assignment."""
    wall, out = _run(["-m", "driftfleet", "solve", scenario, "--json", "--quiet"], cache)
    rt = json.loads(out)["runtime_s"]
    return wall, wall - rt["cost_matrix"] - rt["assignment"]


def _fmt(xs: list[float]) -> str:
    return f"{min(xs):.2f} / {statistics.median(xs):.2f}"


def run(repeats: int, scenario: str, cold_runs: int) -> str:
    cold, warm, outside, imports, bare, warmup = [], [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(max(repeats, cold_runs)):
            if i < cold_runs:
                empty = str(Path(tmp) / f"cold{i}")
                cold.append(solve_seconds(scenario, empty)[0])
            filled = str(Path(tmp) / "cold0")
            if i < repeats:
                w, o = solve_seconds(scenario, filled)
                warm.append(w)
                outside.append(o)
                imports.append(_run(["-c", "import driftfleet.inprocess"], filled)[0])
                bare.append(_run(["-c", "pass"], filled)[0])
                warmup.append(_run(["-m", "driftfleet", "warm-up"], filled)[0])
    lines = [
        f"`driftfleet solve {scenario}` in fresh processes; min / median seconds "
        f"({cold_runs} cold, {repeats} warm).",
        "",
        "| figure | seconds | ratio |",
        "|---|---|---|",
        f"| cold first solve (empty kernel cache) | {_fmt(cold)} | "
        f"{min(cold) / min(warm):.2f} x warm |",
        f"| warm solve | {_fmt(warm)} | 1 |",
        f"| cold minus warm (compilation) | {min(cold) - min(warm):.2f} | |",
        f"| warm: outside planning and assignment | {_fmt(outside)} | "
        f"{min(outside) / min(warm):.2f} of warm |",
        f"| `import driftfleet.inprocess` | {_fmt(imports)} | "
        f"{min(imports) / min(warm):.2f} of warm |",
        f"| bare `python -c pass` | {_fmt(bare)} | |",
        f"| `driftfleet warm-up`, cache filled | {_fmt(warmup)} | |",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cold", type=int, default=1, help="cold runs (each compiles)")
    parser.add_argument("--scenario", default="examples/paper.json")
    parser.add_argument("--out", default=None, help="also write the table here")
    a = parser.parse_args(argv)
    text = run(a.repeats, a.scenario, a.cold)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
