"""The scheduled example end to end: windows, launch times and prizes through the pipeline,
the summary, the route properties and the GPX times, for every algorithm that honours them."""

from __future__ import annotations

import json
from datetime import datetime, timedelta
from typing import Any

import gpxpy
import pytest
from driftfleet.workers.errors import MissionError
from driftfleet.workers.outputs import exports

import driftfleet
from tests.helpers.processes import ROOT

SCENARIO = json.loads((ROOT / "examples" / "scheduled.json").read_text())
START = datetime.fromisoformat(SCENARIO["start_time"].replace("Z", "+00:00"))
OPTIONS: dict[str, dict[str, Any]] = {"hgs": {"max_iterations": 300}}


def seconds(value: Any) -> float | None:
    """A scenario time (seconds after the start or an RFC 3339 instant) as seconds."""
    if value is None or isinstance(value, int | float):
        return value
    return (datetime.fromisoformat(value.replace("Z", "+00:00")) - START).total_seconds()


@pytest.mark.parametrize("algorithm", ["exact", "hgs", "dtaa", "greedy"])
def test_every_visit_meets_its_window_and_the_objective_adds_up(algorithm: str) -> None:
    fc = driftfleet.solve(SCENARIO, algorithm, seed=0, options=OPTIONS.get(algorithm))
    result = fc.model_dump(mode="json")
    s = result["summary"]
    targets = {t["id"]: t for t in SCENARIO["targets"]}
    vehicles = {v["id"]: v for v in SCENARIO["vehicles"]}
    visited: set[str] = set()
    total = 0.0
    for feature in result["features"]:
        p = feature["properties"]
        if p.get("role") != "route" or not p["targets"]:
            continue
        release = seconds(vehicles[p["vehicle"]].get("available_from")) or 0.0
        assert p["eta"][0] == pytest.approx(release)  # it sets off at its launch time
        for k, t in enumerate(p["targets"]):
            visited.add(t)
            earliest, latest = (targets[t].get("time_window") or [None, None])[:2]
            begin = p["arrival"][k] + p["waits"][k]  # service starts after the wait
            if seconds(earliest) is not None:
                assert begin >= seconds(earliest) - 1e-6, (t, begin)
            if seconds(latest) is not None:
                assert begin <= seconds(latest) + 1e-6, (t, begin)
        total += p["travel_time"]  # a route's time: its finish less its departure
        times = [datetime.fromisoformat(x.replace("Z", "+00:00")) for x in p["eta_utc"]]
        assert times[0] == START + timedelta(seconds=release)
    skipped = set(s["skipped"])
    assert skipped == set(targets) - visited
    assert all(targets[t].get("prize") is not None for t in skipped)
    assert s["prizes_lost"] == pytest.approx(sum(targets[t]["prize"] for t in skipped))
    if s["objective_kind"] == "total_time":
        assert s["objective"] == pytest.approx(total + s["prizes_lost"], rel=1e-9)
    assert s["start_time"] == SCENARIO["start_time"]
    assert s["lower_bound"] <= s["objective"] + 1e-6


def test_gpx_of_a_scheduled_mission_carries_times() -> None:
    fc = driftfleet.solve(
        {**SCENARIO, "origin": [4.0, 43.0]}, "hgs", options=OPTIONS["hgs"]
    ).model_dump(mode="json")
    parsed = gpxpy.parse(exports.gpx(fc))
    points = [p for r in parsed.routes for p in r.points]
    assert points and all(p.time is not None for p in points)
    assert min(p.time for p in points) >= START


def test_ga_refuses_a_scheduled_mission_by_name() -> None:
    with pytest.raises(MissionError) as got:
        driftfleet.solve(SCENARIO, "ga")
    assert got.value.path and got.value.path[0] in ("algorithm", "scenario")
