"""Every algorithm on the committed examples gives, bit for bit, what it gave before the
redesign (``tests/golden_examples.py`` wrote the reference)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden_examples import CASES, case_result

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
    assert got["summary"] == want["summary"]
    assert got["features"] == want["features"]
    assert got == want
