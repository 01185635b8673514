"""A scenario field with times becomes a `planning.TimeVaryingField` of frozen frames (the
given values at the given times, linear between, held outside); one time is the plain frozen
field, and the mission's results are bit for bit those without ``times``."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
from driftfleet.schemas.jobs import JobRequest
from driftfleet.schemas.scenario import PlanningInputs, Scenario
from driftfleet.workers import planning
from driftfleet.workers.geo import world
from driftfleet.workers.pipeline.convert import mission_of, planning_inputs
from driftfleet.workers.pipeline.solve import solve_request

from tests.conftest import small_scenario
from tests.schemas.test_field_times import GRID, LINEAR, ROWS, UNIFORM

POINTS = np.array([[0.0, 0.0], [250.0, 750.0], [1000.0, 1000.0], [400.0, 10.0]])


def field_of(field: dict[str, Any], **top: Any) -> planning.Field:
    return world.planning_spec(
        Scenario.model_validate(small_scenario(field=copy.deepcopy(field), **top))
    ).field


def test_uniform_times_are_frames_linear_between_and_held_outside() -> None:
    f = field_of(UNIFORM)
    assert isinstance(f, planning.TimeVaryingField)
    assert f.times == (0.0, 600.0, 1800.0)
    assert [fr.velocity for fr in f.frames] == [(0.1, 0.0), (0.3, -0.2), (0.0, 0.1)]  # type: ignore[union-attr]
    p = POINTS[:1]
    assert f.sample_at(p, 300.0)[0] == pytest.approx([0.2, -0.1])
    assert f.sample_at(p, 1200.0)[0] == pytest.approx([0.15, -0.05])
    assert f.sample_at(p, -50.0).tolist() == [[0.1, 0.0]]
    assert f.sample_at(p, 1e6).tolist() == [[0.0, 0.1]]


def test_linear_frames_carry_gradient_and_offset_per_time() -> None:
    f = field_of(LINEAR)
    assert isinstance(f, planning.TimeVaryingField) and f.times == (0.0, 3600.0)
    first, last = f.frames
    assert first == planning.LinearField(((3e-4, 2e-4), (-2e-4, 3e-4)), (0.1, 0.0))
    assert last == planning.LinearField(((0.0, 0.0), (0.0, 0.0)), (0.0, 0.1))
    half = f.sample_at(POINTS, 1800.0)
    assert half == pytest.approx(0.5 * first.sample(POINTS) + 0.5 * last.sample(POINTS))
    without = field_of({k: v for k, v in LINEAR.items() if k != "offset"})
    assert isinstance(without, planning.TimeVaryingField)
    assert [fr.offset for fr in without.frames] == [(0.0, 0.0), (0.0, 0.0)]  # type: ignore[union-attr]


def test_grid_frames_are_indexed_time_row_column() -> None:
    f = field_of(GRID)
    assert isinstance(f, planning.TimeVaryingField) and f.times == (0.0, 900.0)
    assert all(isinstance(fr, planning.GridField) for fr in f.frames)
    assert f.frames[1].u.tolist() == [[-x for x in row] for row in ROWS]  # type: ignore[union-attr]
    # Node (i=2, j=1) at x = 1000, y = 500: u 0.5 then -0.5, v 0 then 0.1.
    node = np.array([[1000.0, 500.0]])
    assert f.sample_at(node, 0.0).tolist() == [[0.5, 0.0]]
    assert f.sample_at(node, 450.0)[0] == pytest.approx([0.0, 0.05])
    assert f.sample_at(node, 5000.0).tolist() == [[-0.5, 0.1]]


def test_instants_are_seconds_after_the_start_in_the_field() -> None:
    field = dict(UNIFORM, times=["2026-06-01T06:00:00Z", 1200, "2026-06-01T06:30:00Z"])
    f = field_of(field, start_time="2026-06-01T05:50:00Z")
    assert isinstance(f, planning.TimeVaryingField) and f.times == (600.0, 1200.0, 2400.0)


@pytest.mark.parametrize(
    ("timed", "frozen"),
    [
        (
            {"kind": "uniform", "velocity": [[0.2, -0.1]], "times": [300]},
            {"kind": "uniform", "velocity": [0.2, -0.1]},
        ),
        (
            {"kind": "linear", "gradient": [[[3e-4, 2e-4], [-2e-4, 3e-4]]], "times": [0]},
            {"kind": "linear", "gradient": [[3e-4, 2e-4], [-2e-4, 3e-4]]},
        ),
        (
            {"kind": "grid", "spacing": 500, "u": [ROWS], "v": [ROWS], "times": [0]},
            {"kind": "grid", "spacing": 500, "u": ROWS, "v": ROWS},
        ),
    ],
    ids=["uniform", "linear", "grid"],
)
def test_one_time_is_the_frozen_field(timed: dict[str, Any], frozen: dict[str, Any]) -> None:
    f, g = field_of(timed), field_of(frozen)
    assert type(f) is type(g) and f == g
    assert not isinstance(f, planning.TimeVaryingField)


def test_one_time_gives_bit_for_bit_the_results_without_times() -> None:
    def result(field: dict[str, Any]) -> dict[str, Any]:
        scenario = small_scenario(field=field)
        out = solve_request(JobRequest.model_validate({"scenario": scenario, "seed": 1}))
        del out["summary"]["runtime_s"]
        return out

    gradient = [[3e-4, 2e-4], [-2e-4, 3e-4]]
    frozen = result({"kind": "linear", "gradient": gradient, "offset": [0.05, 0]})
    timed = result({"kind": "linear", "gradient": [gradient], "offset": [[0.05, 0]], "times": [0]})
    assert timed == frozen


def test_fields_with_times_survive_the_fan_out_inputs() -> None:
    """A fan-out chunk rebuilds the world from ``planning_inputs``: the same field."""
    no_offset = {k: v for k, v in LINEAR.items() if k != "offset"}
    for field in (UNIFORM, LINEAR, no_offset, GRID):
        s = Scenario.model_validate(small_scenario(field=copy.deepcopy(field)))
        inputs = planning_inputs(s)
        assert inputs["field"]["times"] == [float(t) for t in field["times"]]
        rebuilt = world.planning_spec(PlanningInputs.model_validate(inputs)).field
        assert rebuilt == world.planning_spec(s).field


def test_keys_of_fields_without_times_do_not_change() -> None:
    s = Scenario.model_validate(small_scenario())
    assert "times" not in planning_inputs(s)["field"]
    assert planning_inputs(s)["field"] == small_scenario()["field"]


def test_a_geographic_uniform_field_with_times_is_kept_in_time() -> None:
    scenario = small_scenario(
        crs="EPSG:4326",
        region={"x_min": 4.0, "y_min": 43.0, "x_max": 4.02, "y_max": 43.02},
        grid={"cell_size": 100},
        field=copy.deepcopy(UNIFORM),
    )
    for item, (lon, lat) in zip(
        scenario["targets"] + scenario["vehicles"],
        [(4.005, 43.005), (4.01, 43.015), (4.015, 43.01), (4.018, 43.018)] + [(4.001, 43.001)] * 3,
        strict=False,
    ):
        item["position"] = [lon, lat]
    mission = mission_of(Scenario.model_validate(scenario))
    assert mission.spec is not None
    f = mission.spec.field
    assert isinstance(f, planning.TimeVaryingField) and f.times == (0.0, 600.0, 1800.0)
    assert any(isinstance(o, planning.CellMask) for o in mission.spec.obstacles)
