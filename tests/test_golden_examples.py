"""Every algorithm on the committed examples gives, bit for bit, what it gave before the
redesign (``tests/golden_examples.py`` wrote the reference); headings to the last bit or two
of ``arctan2`` only."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.golden_examples import CASES, case_result

GOLDEN = {
    (c["example"], c["objective"], c["algorithm"]): c["result"]
    for c in json.loads((Path(__file__).parent / "data" / "examples_golden.json").read_text())
}


def known_members(got: Any, want: Any) -> Any:
    """``got`` restricted to the members ``want`` has (recursively in objects and lists)."""
    if isinstance(got, dict) and isinstance(want, dict):
        return {
            k: known_members(got[k], want[k]) if k in want else got[k] for k in got if k in want
        }
    if isinstance(got, list) and isinstance(want, list) and len(got) == len(want):
        return [known_members(g, w) for g, w in zip(got, want, strict=True)]
    return got


def split_headings(features: list[Any]) -> tuple[list[Any], list[float]]:
    """The features without their ``heading`` lists, and those headings, flattened: headings
    come from ``arctan2``, whose last bit numpy's SIMD code may change between releases."""
    rest, headings = [], []
    for f in features:
        props = dict(f["properties"])
        headings.extend(h for h in props.pop("heading", []) or [] if h is not None)
        rest.append({**f, "properties": props})
    return rest, headings


@pytest.mark.parametrize(
    ("example", "objective", "algorithm"),
    [(e, o, a) for e, o, algorithms in CASES for a in algorithms],
)
def test_example_result_unchanged(example: str, objective: str, algorithm: str) -> None:
    got = case_result(example, objective, algorithm)["result"]
    want = GOLDEN[(example, objective, algorithm)]
    # Later members are additions (the contract extends compatibly): compare what was there.
    got = dict(got, features=[f for f in got["features"] if f["properties"]["role"] != "obstacle"])
    got = known_members(got, want)
    # The certified bound may only rise (issue 21: LP bound with cuts, exact's proof); every
    # route, waypoint and other figure stays bit for bit.
    bound, q = got["summary"].pop("lower_bound"), got["summary"].pop("q")
    old_bound = want["summary"]["lower_bound"]
    want = {
        **want,
        "summary": {k: v for k, v in want["summary"].items() if k not in ("lower_bound", "q")},
    }
    assert bound >= old_bound * (1 - 1e-9)
    assert bound <= got["summary"]["objective"] * (1 + 1e-12)
    assert q == pytest.approx(got["summary"]["objective"] / bound, rel=1e-12)
    assert got["summary"] == want["summary"]
    got_features, got_headings = split_headings(got["features"])
    want_features, want_headings = split_headings(want["features"])
    assert got_features == want_features
    assert got_headings == pytest.approx(want_headings, rel=1e-13, abs=1e-15)
    assert {**got, "features": None} == {**want, "features": None}
