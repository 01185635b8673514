"""`summary.time_dependent` and `summary.warnings`: a mission whose last route finishes after
the last time of its current is told so (the current is held as it is then), in seconds after
the start, with UTC instants when the start is known, and for a dataset its last time step."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import assignment
from driftfleet.workers.pipeline.context import PlanStats
from driftfleet.workers.pipeline.convert import mission_of
from driftfleet.workers.pipeline.problem import problem_of
from driftfleet.workers.pipeline.result import data_warnings, route_finishes, summary

import driftfleet
from tests.conftest import matrix_scenario, small_scenario
from tests.geo.helpers import example, scenario_with, store_with, to_bytes

TIMED = {"kind": "uniform", "velocity": [[0.1, 0.0], [0.3, -0.2]], "times": [0, 600]}


def mission(field: dict[str, Any] = TIMED, **top: Any) -> Any:
    return mission_of(Scenario.model_validate(small_scenario(field=copy.deepcopy(field), **top)))


def test_no_warning_while_the_current_lasts() -> None:
    m = mission()
    assert m.time_dependent and m.field_times == (0.0, 600.0)
    assert data_warnings(m, [120.0, 600.0]) == []
    assert data_warnings(m, []) == []


def test_a_mission_past_the_last_time_is_warned_in_seconds() -> None:
    (warning,) = data_warnings(mission(), [120.0, 4000.4, 700.0])
    assert "last route finishes 4000 s after the start" in warning
    assert "the current's last time, 600 s after the start" in warning
    assert "held" in warning


def test_with_a_start_time_the_instants_are_said_in_utc() -> None:
    field = dict(TIMED, times=["2026-06-01T06:00:00Z", "2026-06-01T06:10:00Z"])
    (warning,) = data_warnings(mission(field, start_time="2026-06-01T07:00:00+01:00"), [900.0])
    assert "900 s after the start (2026-06-01T06:15:00Z)" in warning
    assert "600 s after the start (2026-06-01T06:10:00Z)" in warning


def test_a_dataset_names_its_last_time_step() -> None:
    data = to_bytes(example().cmems_dataset((0.0, 12.0, 24.0)))
    store, (dataset_id,) = store_with(data)
    sc = scenario_with(dataset_id, time="varying")
    sc["start_time"] = "2024-06-01T13:00:00Z"
    sc["grid"]["cell_size"] = 2000
    m = mission_of(Scenario.model_validate(sc), store)
    assert m.field_times == (-3600.0, 39600.0)
    assert data_warnings(m, [39600.0]) == []
    (warning,) = data_warnings(m, [40000.0])
    assert "the dataset's last time step, 2024-06-02T00:00:00Z" in warning
    assert "40000 s after the start (2024-06-02T00:06:40Z)" in warning


def test_currents_that_do_not_change_never_warn() -> None:
    m = mission({"kind": "uniform", "velocity": [0.1, 0.0]})
    assert not m.time_dependent and m.field_times is None
    assert data_warnings(m, [1e9]) == []
    one_time = mission({"kind": "uniform", "velocity": [[0.1, 0.0]], "times": [0]})
    assert not one_time.time_dependent and data_warnings(one_time, [1e9]) == []


def summary_of(m: Any, times: np.ndarray) -> dict[str, Any]:
    problem = problem_of(m, times)
    solution = assignment.solve(problem, "greedy", seed=0)
    return summary(m, problem, solution, PlanStats(), True)


def test_the_summary_says_time_dependent_and_warns() -> None:
    m = mission()
    # Travel times given here (the time-dependent planner is not needed to check the wiring):
    # 400 s per leg, so two legs in a row outlast the current's last time (600 s).
    times = np.full((len(m.speeds), m.n + m.m, m.n), 400.0)
    for j in range(m.n):
        times[:, j, j] = 0.0
    s = summary_of(m, times)
    assert s["time_dependent"] is True
    problem = problem_of(m, times)
    finishes = route_finishes(problem, [[0, 1], [], [2]])
    assert finishes == [800.0, 400.0]
    assert len(s["warnings"]) == 1 and "after the current's last time, 600 s" in s["warnings"][0]
    frozen = mission({"kind": "uniform", "velocity": [0.1, 0.0]})
    s = summary_of(frozen, times)
    assert s["time_dependent"] is False and s["warnings"] == []


@pytest.mark.parametrize(
    "scenario", [small_scenario(), matrix_scenario()], ids=["planned", "given"]
)
def test_frozen_and_given_missions_say_false_and_warn_of_nothing(scenario: dict[str, Any]) -> None:
    fc = driftfleet.solve(scenario, "greedy")
    assert fc.summary.time_dependent is False and fc.summary.warnings == []
    dumped = fc.model_dump(mode="json")["summary"]
    assert dumped["time_dependent"] is False and dumped["warnings"] == []
