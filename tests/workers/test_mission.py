"""Mission constraints through the whole pipeline (driftfleet.solve): recovery points,
service-time ETAs, makespan, infeasible endurances, and caller-given matrices with end nodes."""

from __future__ import annotations

import math
from typing import Any

import pytest

import driftfleet
from tests.conftest import small_scenario
from tests.geojson_check import assert_valid_result


def end_matrix_scenario(service: float = 0.0) -> dict[str, Any]:
    """One vehicle, two targets; the recovery point is node 'V1:end' of the matrix."""
    return {
        "targets": [
            {"id": "T1", "position": [0, 10], "demands": ["A"], "service_time": service},
            {"id": "T2", "position": [10, 10], "demands": ["A"], "service_time": service},
        ],
        "vehicles": [{"id": "V1", "position": [0, 0], "capability": "A", "end": [0, 0]}],
        "cost_matrix": {
            "nodes": ["T1", "T2", "V1", "V1:end"],
            # Only the column into V1:end is read from the last node; its row is unused.
            "times": [[0, 10, 10, 10], [12, 0, 14, 30], [10, 14, 0, 0], [10, 14, 0, 0]],
        },
    }


def route(fc: Any, vehicle: str) -> dict[str, Any]:
    return next(f for f in fc.features if f.id == vehicle).model_dump()


@pytest.mark.parametrize("algorithm", ["exact", "hgs", "dtaa", "greedy"])
def test_final_leg_counts_and_the_route_ends_at_the_recovery_point(algorithm: str) -> None:
    # Open, V1 -> T1 -> T2 (20 s) is best; with the leg home, V1 -> T2 -> T1 -> end (36 s)
    # beats 20 + 30. Service adds 2 x 5 s.
    opts = {"max_iterations": 200} if algorithm == "hgs" else None
    fc = driftfleet.solve(end_matrix_scenario(service=5.0), algorithm, options=opts)
    if algorithm in ("exact", "hgs"):
        assert fc.summary.routes == {"V1": ["T2", "T1"]}
        assert fc.summary.objective == 46.0
    v1 = route(fc, "V1")
    assert v1["geometry"]["coordinates"][-1] == [0.0, 0.0]
    assert v1["properties"]["travel_time"] == fc.summary.objective
    assert_valid_result(fc.model_dump(mode="json"), end_matrix_scenario(service=5.0))


def test_end_node_of_a_vehicle_without_end_is_refused() -> None:
    scenario = end_matrix_scenario()
    del scenario["vehicles"][0]["end"]
    with pytest.raises(driftfleet.InvalidInputError, match="V1:end") as info:
        driftfleet.solve(scenario, "exact")
    assert info.value.path == ("scenario", "cost_matrix", "nodes")


def test_missing_end_node_is_named() -> None:
    scenario = end_matrix_scenario()
    scenario["cost_matrix"]["nodes"][3] = "T9"
    with pytest.raises(driftfleet.InvalidInputError, match="V1:end"):
        driftfleet.solve(scenario, "exact")


@pytest.mark.parametrize("objective", ["total_time", "makespan"])
def test_planned_routes_end_at_end_with_service_in_the_etas(objective: str) -> None:
    scenario = small_scenario()
    scenario["targets"][0]["service_time"] = 120.0
    scenario["targets"][1]["service_time"] = 60.0
    scenario["vehicles"][0]["end"] = [150.0, 150.0]
    scenario["vehicles"][2]["end"] = [300.0, 420.0]
    for algorithm in ("exact", "hgs", "dtaa", "greedy"):
        opts = {"max_iterations": 200} if algorithm == "hgs" else None
        fc = driftfleet.solve(scenario, algorithm, options=opts, objective=objective)
        data = fc.model_dump(mode="json")
        assert_valid_result(data, scenario)
        s = fc.summary
        assert s.objective_kind == objective
        assert s.objective == (s.makespan if objective == "makespan" else s.total_time)
        assert s.lower_bound <= s.objective * (1 + 1e-9)
        for f in data["features"]:
            p = f["properties"]
            if p["role"] == "route":
                service = sum(
                    t.get("service_time", 0.0)
                    for t in scenario["targets"]
                    if t["id"] in p["targets"]
                )
                assert p["travel_time"] == pytest.approx(sum(p["leg_times"]) + service)


def test_recovery_point_lengthens_the_optimum() -> None:
    scenario = small_scenario()
    open_ = driftfleet.solve(scenario, "exact").summary
    scenario["vehicles"][0]["end"] = [100.0, 100.0]
    scenario["vehicles"][1]["end"] = [900.0, 100.0]
    home = driftfleet.solve(scenario, "exact").summary
    assert home.objective > open_.objective
    assert home.lower_bound <= home.objective


def test_infeasible_endurance_fails_with_the_targets_named() -> None:
    scenario = small_scenario()
    for v in scenario["vehicles"]:
        v["endurance"] = 300.0
    with pytest.raises(driftfleet.InfeasibleError) as info:
        driftfleet.solve(scenario, "dtaa")
    assert info.value.code == "infeasible"
    assert info.value.path[:2] == ("scenario", "targets")
    assert "capability" in info.value.message and "T" in info.value.message


def test_end_in_an_obstacle_is_a_planning_error() -> None:
    scenario = small_scenario()
    scenario["vehicles"][1]["end"] = [410.0, 400.0]  # inside the example's obstacle
    with pytest.raises(driftfleet.PlanningError) as info:
        driftfleet.solve(scenario, "dtaa")
    assert info.value.path == ("scenario", "vehicles", 1, "end")


def test_endurance_is_met_by_every_route() -> None:
    scenario = small_scenario()
    free = driftfleet.solve(scenario, "exact").summary
    longest = free.makespan
    assert longest is not None
    for v in scenario["vehicles"]:
        v["endurance"] = 0.9 * longest
    for algorithm in ("exact", "hgs"):
        opts = {"max_iterations": 200} if algorithm == "hgs" else None
        fc = driftfleet.solve(scenario, algorithm, options=opts)
        for f in fc.features:
            if f.properties["role"] == "route":
                assert f.properties["travel_time"] <= 0.9 * longest * (1 + 1e-9)
        assert fc.summary.objective >= free.objective
        assert not math.isnan(fc.summary.objective)
