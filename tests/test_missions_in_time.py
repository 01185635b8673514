"""Whole missions in a current that changes in time (`pipeline.time_plan`): the order a tide
calls for, the result timed by its own routes, the routes executed by an independent
simulation in the moving field."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from driftfleet.workers.assignment import objective
from driftfleet.workers.pipeline.context import Context, PlanStats
from driftfleet.workers.pipeline.convert import mission_of
from driftfleet.workers.pipeline.time_plan import flown, plan_in_time
from driftfleet.workers.planning import GridField, TimeVaryingField, UniformField

from driftfleet.inprocess import job_request, solve
from tests.test_time_search import simulate

PERIOD = 12.42 * 3600.0


def tide_field(amplitude: float = 0.5, hours: float = 36.0, step: float = 1800.0) -> dict[str, Any]:
    """A uniform east-west tide, flooding east first."""
    times = [float(t) for t in np.arange(0.0, hours * 3600 + 1, step)]
    velocity = [
        [round(amplitude * math.sin(2 * math.pi * t / PERIOD + 0.5), 9), 0.0] for t in times
    ]
    return {"kind": "uniform", "times": times, "velocity": velocity}


def mission(field: dict[str, Any], targets: list[list[float]], **extra: Any) -> dict[str, Any]:
    return {
        "region": {"x_min": -30_000, "y_min": -10_000, "x_max": 30_000, "y_max": 10_000},
        "grid": {"cell_size": 1000},
        "field": field,
        "targets": [
            {"id": f"T{i + 1}", "position": p, "demands": ["survey"]} for i, p in enumerate(targets)
        ],
        "vehicles": [{"id": "V1", "position": [0.0, 0.0], "capability": "survey", "speed": 1.0}],
        **extra,
    }


def routes(result: Any) -> list[dict[str, Any]]:
    fc = result if isinstance(result, dict) else result.model_dump()
    return [f for f in fc["features"] if f["properties"].get("role") == "route"]


def summary(result: Any) -> dict[str, Any]:
    fc = result if isinstance(result, dict) else result.model_dump()
    return fc["summary"]


def order(result: Any) -> list[str]:
    return summary(result)["routes"]["V1"]


def field_of(spec: dict[str, Any]) -> TimeVaryingField:
    if spec["kind"] == "uniform":
        frames = tuple(UniformField(tuple(v)) for v in spec["velocity"])
    else:
        frames = tuple(
            GridField(tuple(spec["origin"]), spec["spacing"], np.array(u), np.array(v))
            for u, v in zip(spec["u"], spec["v"], strict=True)
        )
    return TimeVaryingField(tuple(spec["times"]), frames)


def test_a_tour_whose_best_order_depends_on_the_tide() -> None:
    # East 12 km and west 12 km of the start. Frozen at the flood, going west first against
    # it and coming back with it is best; in time the ebb turns the current west, so the plan
    # rides the flood east first and the ebb back west.
    targets = [[12_000.0, 0.0], [-12_000.0, 0.0]]
    tide = tide_field()
    frozen = {"kind": "uniform", "velocity": tide["velocity"][0]}
    timed = solve(mission(tide, targets), "exact")
    still = solve(mission(frozen, targets), "exact")
    assert summary(timed)["time_dependent"] and not summary(still)["time_dependent"]
    assert order(timed) != order(still)
    # The frozen plan's order, flown in the moving field, is slower than the plan in time.
    frozen_order = [int(t[1:]) - 1 for t in order(still)]
    m = mission_of(job_request(mission(tide, targets), "exact").scenario, None)
    plan = plan_in_time(m, Context(), PlanStats())
    problem, _ = flown(m, plan, [frozen_order])
    assert summary(timed)["objective"] < objective(problem, [frozen_order]) * 0.97
    assert summary(timed)["lower_bound"] <= summary(timed)["objective"]


def test_the_objective_is_the_routes_own_time_and_the_etas_execute() -> None:
    times = [float(t) for t in np.arange(0.0, 30 * 3600 + 1, 3600.0)]
    x = np.linspace(-30_000, 30_000, 13)
    y = np.linspace(-10_000, 10_000, 5)
    xx, yy = np.meshgrid(x, y)
    us, vs = [], []
    for t in times:
        phase = 2 * math.pi * t / PERIOD
        us.append((0.45 * np.cos(phase) * np.cos(math.pi * yy / 20_000)).round(6).tolist())
        vs.append((0.2 * np.sin(phase) * np.sin(math.pi * xx / 60_000)).round(6).tolist())
    field = {
        "kind": "grid",
        "origin": [-30_000.0, -10_000.0],
        "spacing": 5000.0,
        "times": times,
        "u": us,
        "v": vs,
    }
    scenario = mission(
        field,
        [[14_000.0, 4000.0], [-9000.0, -6000.0], [21_000.0, -3000.0], [-20_000.0, 5000.0]],
        start_time="2026-03-01T06:00:00Z",
    )
    scenario["targets"][1]["service_time"] = 900.0
    scenario["targets"][2]["time_window"] = [0.0, 40 * 3600.0]
    scenario["vehicles"][0]["end"] = [0.0, 1000.0]
    result = solve(scenario, "hgs", options={"time_limit": 1.0})
    s = summary(result)
    assert s["time_dependent"]
    assert s["time_model"]["departures"] >= 4
    (route,) = routes(result)
    props = route["properties"]
    eta = np.array(props["eta"], dtype=float)
    assert np.all(np.diff(eta) >= 0)
    # total_time of one route from its release at 0: its finish.
    assert s["objective"] == pytest.approx(eta[-1], rel=1e-9)
    assert s["objective"] == pytest.approx(props["travel_time"], rel=1e-9)
    assert len(props["eta_utc"]) == len(eta)
    # Every moving segment, executed from its own start time through the moving field,
    # arrives when the route says (waits and holds are the segments that do not move).
    pts = np.array(route["geometry"]["coordinates"], dtype=float)
    tv = field_of(field)
    # A target's joint carries its arrival; the vehicle leaves it at its departure (after
    # waits and service).
    where = {tuple(t["position"]): i for i, t in enumerate(scenario["targets"])}
    leaves = {
        where[tuple(scenario["targets"][int(t[1:]) - 1]["position"])]: d
        for t, d in zip(props["targets"], props["departure"], strict=True)
    }
    checked = 0
    for a in range(len(pts) - 1):
        if np.hypot(*(pts[a + 1] - pts[a])) < 1e-6:
            continue
        start = eta[a]
        at = where.get(tuple(pts[a].tolist()))
        if at is not None and at in leaves and abs(leaves[at] - eta[a]) > 1e-9:
            start = leaves[at] if eta[a + 1] > leaves[at] else eta[a]
        got = simulate(tv, pts[a : a + 2], start, steps=60)
        assert got[-1] == pytest.approx(eta[a + 1], rel=5e-3, abs=10.0)
        checked += 1
    assert checked >= 4
    # The route ends at its recovery point.
    assert pts[-1].tolist() == pytest.approx([0.0, 1000.0])


def test_steady_frames_in_time_match_the_frozen_plan() -> None:
    targets = [[12_000.0, 3000.0], [-8000.0, -5000.0], [20_000.0, -6000.0]]
    frozen = {"kind": "uniform", "velocity": [0.3, 0.1]}
    steady = {"kind": "uniform", "times": [0.0, 86_400.0], "velocity": [[0.3, 0.1], [0.3, 0.1]]}
    a = summary(solve(mission(frozen, targets), "exact"))
    b = summary(solve(mission(steady, targets), "exact"))
    assert b["time_dependent"] and not a["time_dependent"]
    assert a["routes"] == b["routes"]
    assert b["objective"] == pytest.approx(a["objective"], rel=1e-3)


ROOT = Path(__file__).resolve().parent.parent


def test_the_tide_example_is_planned_in_time() -> None:
    scenario = json.loads((ROOT / "examples" / "tide.json").read_text())
    s = summary(solve(scenario, "dtaa"))
    assert s["time_dependent"] and s["start_time"] == "2026-03-20T04:00:00Z"
    assert s["lower_bound"] <= s["objective"]


def test_the_gulf_example_read_in_time() -> None:
    scenario = json.loads((ROOT / "examples" / "gulf_in_time.json").read_text())
    nc = ROOT / "examples" / "gulf_currents.nc"
    timed = summary(solve(scenario, "dtaa", currents=nc, time="varying"))
    assert timed["time_dependent"]
    assert any("outlasts" in w for w in timed["warnings"])
    frozen = summary(solve(scenario, "dtaa", currents=nc))
    assert not frozen["time_dependent"] and not frozen["warnings"]
