"""Scenario fields of the scheduling extension: start_time, available_from, time_window,
prize; RFC 3339 instants become seconds after start_time, bad input names its field."""

from __future__ import annotations

import copy
import math
from datetime import UTC, datetime
from typing import Any

import pytest
from driftfleet.schemas.scenario import Scenario, instant_after, start_time_text
from pydantic import ValidationError

BASE: dict[str, Any] = {
    "targets": [
        {"id": "T1", "position": [10, 10], "demands": ["A"]},
        {"id": "T2", "position": [20, 10], "demands": ["A", "B"]},
    ],
    "vehicles": [
        {"id": "V1", "position": [0, 0], "capability": "A"},
        {"id": "V2", "position": [0, 0], "capability": "B"},
    ],
    "cost_matrix": {
        "nodes": ["T1", "T2", "V1", "V2"],
        "times": [[0, 5, 5, 5], [5, 0, 5, 5], [5, 5, 0, 5], [5, 5, 5, 0]],
    },
}


def scenario(**changes: Any) -> dict[str, Any]:
    out = copy.deepcopy(BASE)
    for key, value in changes.items():
        kind, index, field = key.split("__") if "__" in key else (key, None, None)
        if index is None:
            out[kind] = value
        else:
            out[kind][int(index)][field] = value
    return out


def locs(err: ValidationError) -> list[tuple[Any, ...]]:
    return [tuple(e["loc"]) for e in err.errors()]


def test_defaults_keep_old_scenarios_unchanged() -> None:
    s = Scenario.model_validate(BASE)
    assert s.start_time is None
    assert s.time_windows() == [(0.0, math.inf)] * 2
    assert s.prizes() == [math.inf, math.inf] and s.releases() == [0.0, 0.0]
    dumped = s.model_dump(exclude_defaults=True)
    assert (
        "time_window" not in dumped["targets"][0] and "available_from" not in dumped["vehicles"][0]
    )


def test_rfc3339_instants_become_seconds_after_start_time() -> None:
    s = Scenario.model_validate(
        scenario(
            start_time="2026-06-01T08:00:00+02:00",  # 06:00 UTC
            targets__0__time_window=["2026-06-01T06:30:00Z", 7200],
            targets__0__prize=120,
            targets__1__time_window=[None, "2026-06-01T07:00:00.5Z"],
            vehicles__1__available_from="2026-06-01T06:05:00Z",
            vehicles__0__available_from=30,
        )
    )
    assert s.time_windows() == [(1800.0, 7200.0), (0.0, 3600.5)]
    assert s.releases() == [30.0, 300.0] and s.prizes() == [120.0, math.inf]
    assert start_time_text(s.start_time) == "2026-06-01T06:00:00Z"
    assert instant_after(s.start_time, 90.25) == "2026-06-01T06:01:30.250000Z"
    # The pipeline sees plain seconds, also in a dump (which validates again unchanged).
    again = Scenario.model_validate(s.model_dump(mode="json"))
    assert again.time_windows() == s.time_windows() and again.releases() == s.releases()


def test_instants_need_start_time() -> None:
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate(
            scenario(
                targets__0__time_window=[0, "2026-06-01T07:00:00Z"],
                vehicles__0__available_from="2026-06-01T06:00:00Z",
            )
        )
    assert locs(err.value) == [("targets", 0, "time_window", 1), ("vehicles", 0, "available_from")]
    assert "needs start_time" in str(err.value)


@pytest.mark.parametrize(
    ("changes", "loc"),
    [
        ({"targets__0__time_window": [500, 100]}, ("targets", 0, "time_window")),
        ({"targets__0__time_window": [None, -5]}, ("targets", 0, "time_window", 1)),
        ({"targets__0__prize": -1}, ("targets", 0, "prize")),
        ({"targets__1__prize": 10}, ("targets", 1, "prize")),  # two demands
        ({"vehicles__0__available_from": -1}, ("vehicles", 0, "available_from")),
        (
            {
                "start_time": "2026-06-01T06:00:00Z",
                "vehicles__0__available_from": "2026-06-01T05:00:00Z",
            },
            ("vehicles", 0, "available_from"),
        ),
        ({"start_time": "2026-06-01T06:00:00"}, ("start_time",)),  # no offset: not RFC 3339
    ],
)
def test_bad_time_fields_name_their_path(changes: dict[str, Any], loc: tuple[Any, ...]) -> None:
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate(scenario(**changes))
    assert loc in locs(err.value)


def test_start_time_is_kept_as_an_aware_instant() -> None:
    s = Scenario.model_validate(scenario(start_time="2026-06-01T06:00:00Z"))
    assert s.start_time == datetime(2026, 6, 1, 6, tzinfo=UTC)


def test_start_time_is_text_not_a_unix_time() -> None:
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate(scenario(start_time=0))
    assert ("start_time",) in locs(err.value)
