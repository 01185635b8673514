"""Every algorithm on the committed examples gives, bit for bit, what it gave before the
redesign (``tests/golden_examples.py`` wrote the reference)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden_examples import CASES, case_result

BOUND_FIELDS = ("bound_method", "gap", "optimal")  # added with the LP bound, not in the reference
GOLDEN = {
    (c["example"], c["objective"], c["algorithm"]): c["result"]
    for c in json.loads((Path(__file__).parent / "data" / "examples_golden.json").read_text())
}


@pytest.mark.parametrize(
    ("example", "objective", "algorithm"),
    [(e, o, a) for e, o, algorithms in CASES for a in algorithms],
)
def test_example_result_unchanged(example: str, objective: str, algorithm: str) -> None:
    got = case_result(example, objective, algorithm)["result"]
    want = GOLDEN[(example, objective, algorithm)]
    # The certified bound may only rise (issue 21: LP bound with cuts, exact's proof); every
    # route, waypoint and other figure stays bit for bit.
    bound, q = got["summary"].pop("lower_bound"), got["summary"].pop("q")
    for name in BOUND_FIELDS:
        got["summary"].pop(name, None)
    old_bound = want["summary"]["lower_bound"]
    want = {
        **want,
        "summary": {k: v for k, v in want["summary"].items() if k not in ("lower_bound", "q")},
    }
    assert bound >= old_bound * (1 - 1e-9)
    assert bound <= got["summary"]["objective"] * (1 + 1e-12)
    assert q == pytest.approx(got["summary"]["objective"] / bound, rel=1e-12)
    assert got["summary"] == want["summary"]
    assert got["features"] == want["features"]
    assert got == want
