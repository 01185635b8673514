"""Reference results of every algorithm on the committed examples, written by the code before
the redesign: ``python -m tests.golden_examples tests/data/examples_golden.json``.

``tests/test_golden_examples.py`` compares today's results with them bit for bit: a refactor
that changes no behaviour leaves every route, waypoint and figure as it was.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import driftfleet

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ALGORITHMS = ("dtaa", "greedy", "ga", "hgs", "exact")
OPTIONS: dict[str, dict[str, Any]] = {"hgs": {"max_iterations": 200}, "ga": {"generations": 30}}
#: (example, objective, algorithms); exact only where each capability has few targets.
CASES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("paper", "total_time", ("dtaa", "greedy", "ga", "hgs")),
    ("mission", "total_time", ALGORITHMS[:2] + ALGORITHMS[3:]),
    ("mission", "makespan", ("dtaa", "greedy", "hgs", "exact")),
    ("gulf", "total_time", ALGORITHMS),
)


def case_result(example: str, objective: str, algorithm: str) -> dict[str, Any]:
    """One example solved by one algorithm: the result less its run times, floats as repr."""
    scenario = json.loads((EXAMPLES / f"{example}.json").read_text())
    currents = EXAMPLES / "gulf_currents.nc" if example == "gulf" else None
    fc = driftfleet.solve(
        scenario,
        algorithm,
        seed=3,
        options=OPTIONS.get(algorithm, {}),
        objective=objective,
        currents=currents,
    )
    data = fc.model_dump(mode="json")
    data["summary"].pop("runtime_s", None)
    _drop_added_defaults(data)
    text = json.dumps(data, sort_keys=True, allow_nan=True)
    return {
        "example": example,
        "objective": objective,
        "algorithm": algorithm,
        "result": json.loads(text),
    }


#: Members later contract extensions added, at the values that mean "not used": dropped, so
#: the comparison stays bit for bit on everything the reference holds.
ADDED_SUMMARY = {"start_time": None, "skipped": [], "prizes_lost": 0.0}
ADDED_ROUTE = {"waits": None, "eta_utc": None}


def _drop_added_defaults(data: dict[str, Any]) -> None:
    for key, default in ADDED_SUMMARY.items():
        if key in data["summary"] and data["summary"][key] == default:
            del data["summary"][key]
    for feature in data["features"]:
        props = feature["properties"]
        for key, default in ADDED_ROUTE.items():
            if key in props and props[key] == default:
                del props[key]


def results() -> list[dict[str, Any]]:
    """Every case of :data:`CASES`."""
    return [case_result(e, o, a) for e, o, algorithms in CASES for a in algorithms]


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(json.dumps(results(), sort_keys=True, indent=None) + "\n")
