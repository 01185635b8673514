"""The scenario and job-request models on their own: what they accept, refuse, and where."""

from __future__ import annotations

from typing import Any

import pytest
from driftfleet.schemas import JobRequest, Scenario
from pydantic import ValidationError

from driftfleet import limits
from tests.helpers.scenarios import matrix_scenario, small_scenario


def locs(exc: pytest.ExceptionInfo[ValidationError]) -> list[tuple[Any, ...]]:
    return [tuple(e["loc"]) for e in exc.value.errors()]


def test_the_small_example_parses_with_its_defaults() -> None:
    s = Scenario.model_validate(small_scenario())
    assert [t.id for t in s.targets] == ["T1", "T2", "T3", "T4"]
    assert s.grid is not None and s.grid.stencil == 16
    assert s.vehicles[2].speed == 1.5


def test_a_cost_matrix_scenario_needs_no_field() -> None:
    s = Scenario.model_validate(matrix_scenario())
    assert s.cost_matrix is not None and s.field is None


def test_without_field_or_matrix_the_field_is_required() -> None:
    data = small_scenario()
    del data["field"]
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert ("field",) in locs(info)


def test_numbers_are_strict_and_finite() -> None:
    data = small_scenario()
    data["vehicles"][0]["speed"] = "1.0"
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert ("vehicles", 0, "speed") in locs(info)
    data = small_scenario()
    data["targets"][1]["position"] = [float("nan"), 3.0]
    with pytest.raises(ValidationError):
        Scenario.model_validate(data)


def test_unknown_fields_are_refused_by_name() -> None:
    data = small_scenario()
    data["targets"][0]["colour"] = "red"
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert ("targets", 0, "colour") in locs(info)


def test_duplicate_ids_point_at_the_second_one() -> None:
    data = small_scenario()
    data["targets"][2]["id"] = "T1"
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert any(loc[:2] == ("targets", 2) for loc in locs(info))


def test_positions_outside_the_region_are_refused_with_their_path() -> None:
    data = small_scenario()
    data["vehicles"][1]["position"] = [1500, 100]
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert ("vehicles", 1, "position") in locs(info)


def test_a_demand_no_vehicle_has_is_refused() -> None:
    data = small_scenario()
    data["targets"][0]["demands"] = ["Z"]
    with pytest.raises(ValidationError) as info:
        Scenario.model_validate(data)
    assert any(loc[:2] == ("targets", 0) for loc in locs(info))


@pytest.mark.parametrize(
    ("side", "cell", "accepted"),
    [
        (700.0, 0.7, True),  # exactly 1000 x 1000 cells, whatever the rounding of 700 / 0.7
        (1000.0, 1.0, True),
        (1000.0, 0.999, False),  # 1002 x 1002 cells
    ],
)
def test_the_cell_limit_uses_the_planners_cell_count(
    side: float, cell: float, accepted: bool
) -> None:
    data = matrix_scenario()
    del data["cost_matrix"]
    data.update(
        region={"x_min": 0, "y_min": 0, "x_max": side, "y_max": side},
        grid={"cell_size": cell},
        field={"kind": "uniform", "velocity": [0, 0]},
    )
    data["targets"] = [{"id": "T1", "position": [1, 1], "demands": ["A"]}]
    if accepted:
        Scenario.model_validate(data)
    else:
        with pytest.raises(ValidationError) as info:
            Scenario.model_validate(data)
        assert ("grid", "cell_size") in locs(info)
    assert limits.grid_shape(side, side, cell) == (limits.cells_along(side, cell),) * 2


def test_the_planner_counts_cells_with_the_same_formula() -> None:
    from driftfleet.workers.planning import PlanningSpec, Region, UniformField

    spec = PlanningSpec(Region(0, 0, 700, 700), 0.7, 8, UniformField((0.0, 0.0)))
    assert spec.shape == limits.grid_shape(700, 700, 0.7) == (1000, 1000)


def test_job_request_defaults_and_algorithm_choices() -> None:
    request = JobRequest.model_validate({"scenario": matrix_scenario()})
    assert (request.algorithm, request.seed, dict(request.options)) == ("dtaa", 0, {})
    with pytest.raises(ValidationError) as info:
        JobRequest.model_validate({"scenario": matrix_scenario(), "algorithm": "simplex"})
    assert ("algorithm",) in locs(info)
    with pytest.raises(ValidationError):
        JobRequest.model_validate({"scenario": matrix_scenario(), "seed": -1})


def test_the_wire_algorithm_list_is_the_solvers_registry() -> None:
    from driftfleet.workers.assignment import ALGORITHMS as SOLVERS
    from driftfleet_client.models import ALGORITHMS as WIRE

    assert WIRE == SOLVERS
