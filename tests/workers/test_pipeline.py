from __future__ import annotations

import json
import math
import subprocess
import sys

from driftfleet.workers.geo import world
from driftfleet.workers.pipeline import Context, cache
from driftfleet.workers.runtime.jobs import execute

from tests.helpers.processes import ROOT
from tests.helpers.scenarios import small_scenario


def test_a_tiny_cache_that_evicts_everything_changes_nothing() -> None:
    request = {"scenario": small_scenario(), "algorithm": "greedy"}
    roomy = execute(request, Context())["result"]
    tiny = execute(request, Context(store=cache.MemoryStore(max_bytes=1000)))["result"]
    assert tiny["features"] == roomy["features"]
    assert tiny["summary"]["objective"] == roomy["summary"]["objective"]


def zero_bound_request() -> dict:
    # The vehicle sits where both targets are (0 s), and T1 <-> T2 takes 5 s: both bounds
    # are 0 while any solution costs 5 s, so q is undefined.
    return {
        "scenario": {
            "targets": [
                {"id": "T1", "position": [0, 0], "demands": ["A"]},
                {"id": "T2", "position": [0, 0], "demands": ["A"]},
            ],
            "vehicles": [{"id": "V1", "position": [0, 0], "capability": "A"}],
            "cost_matrix": {
                "nodes": ["T1", "T2", "V1"],
                "times": [[0, 5, 0], [5, 0, 0], [0, 0, 0]],
            },
        },
        "algorithm": "exact",
    }


def test_undefined_q_is_null_not_infinity() -> None:
    summary = execute(zero_bound_request(), Context())["result"]["summary"]
    assert summary["objective"] == 5.0
    assert summary["paper_lower_bound"] == 0.0 and summary["paper_q"] is None
    for value in (summary["q"], summary["paper_q"]):
        assert value is None or math.isfinite(value)


def test_cli_json_stays_valid_json_when_q_is_undefined(tmp_path) -> None:
    path = tmp_path / "zero.json"
    path.write_text(json.dumps(zero_bound_request()))
    r = subprocess.run(
        [sys.executable, "-m", "driftfleet", "solve", str(path), "--json", "-a", "exact"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "Infinity" not in r.stdout and json.loads(r.stdout)["paper_q"] is None


def test_a_job_past_its_deadline_stops_with_timeout() -> None:
    import time

    from driftfleet.paper.scenarios import paper_scenario

    request = {
        "scenario": paper_scenario(50, 1, 0),
        "algorithm": "ga",
        "options": {"generations": 100000},
    }
    started = time.monotonic()
    out = execute(request, Context(deadline=time.monotonic() + 1.0, timeout_s=1.0))
    assert out["error"]["code"] == "timeout" and "1 s" in out["error"]["message"]
    assert time.monotonic() - started < 30  # stopped long before 100,000 generations


def test_progress_rises_steadily_across_speed_profiles() -> None:
    seen: list[float] = []
    scenario = small_scenario()  # two speeds
    assert len({v["speed"] for v in scenario["vehicles"]}) == 2
    execute({"scenario": scenario, "algorithm": "greedy"}, Context(progress=seen.append))
    assert seen == sorted(seen) and seen[-1] == 1.0
    assert any(0.25 < x < 0.5 for x in seen), seen  # the second speed's fields, in steps


def _strong_current_request(target: list[float], planner: str = "anyangle") -> dict:
    # 3 m/s eastward, a 1 m/s vehicle at (100, 500): it can hold courses within 19.5 deg of
    # east only. The wall makes the second target walled off instead.
    return {
        "scenario": {
            "region": {"x_min": 0, "y_min": 0, "x_max": 1000, "y_max": 1000},
            "grid": {"cell_size": 10, "planner": planner},
            "field": {"kind": "uniform", "velocity": [3.0, 0.0]},
            "targets": [{"id": "T1", "position": target, "demands": ["A"]}],
            "vehicles": [{"id": "V1", "position": [100, 500], "capability": "A", "speed": 1.0}],
        },
        "algorithm": "greedy",
    }


def test_a_target_in_the_reachable_cone_is_reached_and_one_outside_says_why() -> None:
    import numpy as np

    # 8 degrees off the current, 600 m away: reachable (the stencil says it is not).
    off = np.radians(8.0)
    inside = [100 + 600 * np.cos(off), 500 + 600 * np.sin(off)]
    done = execute(_strong_current_request(inside), Context())
    assert "result" in done, done
    stencil = execute(_strong_current_request(inside, "stencil"), Context())["error"]
    assert (
        stencil["code"] == "unreachable" and "stencil's 16 move directions" in (stencil["message"])
    )
    # 40 degrees off: outside the cone, whatever the route.
    outside = [100 + 300 * np.cos(0.7), 500 + 300 * np.sin(0.7)]
    error = execute(_strong_current_request(outside), Context())["error"]
    assert error["code"] == "unreachable"
    assert error["path"][:3] == ["scenario", "targets", 0]
    assert "T1" in error["message"] and "current is faster than the vehicle" in error["message"]


def test_a_walled_off_target_blames_the_obstacles() -> None:
    request = _strong_current_request([700.0, 500.0])
    request["scenario"]["obstacles"] = [
        {"kind": "rectangle", "x": [600, 800], "y": [400, 410]},
        {"kind": "rectangle", "x": [600, 800], "y": [590, 600]},
        {"kind": "rectangle", "x": [600, 610], "y": [400, 600]},
        {"kind": "rectangle", "x": [790, 800], "y": [400, 600]},
    ]
    error = execute(request, Context())["error"]
    assert error["code"] == "unreachable" and "obstacles wall it off" in error["message"]


def test_the_planner_is_part_of_the_cache_key() -> None:
    from driftfleet.schemas.scenario import Scenario
    from driftfleet.workers.pipeline.convert import planning_inputs

    keys = {}
    for planner in ("anyangle", "stencil"):
        scenario = Scenario.model_validate(
            small_scenario(grid={"cell_size": 25, "planner": planner})
        )
        keys[planner] = cache.graph_key(planning_inputs(scenario), 1.0)
    assert keys["anyangle"] != keys["stencil"]
    assert Scenario.model_validate(small_scenario()).grid.planner == "anyangle"


def test_streaming_fields_gives_the_same_matrix_routes_and_etas() -> None:
    # A job above its fields budget keeps only matrix columns and plans its legs' fields
    # again; the result must be the one of a job that keeps every field, bit for bit.
    request = {"scenario": small_scenario(), "algorithm": "dtaa"}
    kept = execute(request, Context())["result"]
    store = cache.MemoryStore()
    streamed = execute(request, Context(store=store, fields_in_memory_bytes=0))["result"]
    assert streamed["features"] == kept["features"]
    for name in ("objective", "routes", "lower_bound", "rounds", "messages"):
        assert streamed["summary"][name] == kept["summary"][name]
    rt = streamed["summary"]["runtime_s"]
    assert rt["fields_replanned"] > 0 and rt["cache_bytes"] > 0
    # The identical job answers from the cached columns and legs: nothing planned or loaded.
    again = execute(request, Context(store=store, fields_in_memory_bytes=0))["result"]
    assert again["features"] == kept["features"]
    rt = again["summary"]["runtime_s"]
    assert rt["cache_hit"] is True and rt["fields_computed"] == rt["fields_replanned"] == 0


def test_pipeline_matrix_and_legs_equal_the_pure_planner() -> None:
    import numpy as np
    from driftfleet.schemas.scenario import Scenario
    from driftfleet.workers import planning
    from driftfleet.workers.pipeline import PlanStats, mission_of
    from driftfleet.workers.pipeline.matrix import plan

    scenario = Scenario.model_validate(small_scenario())
    mission = mission_of(scenario)
    targets, vehicles = mission.targets, mission.vehicles
    speeds = [v.speed for v in scenario.vehicles]
    pure = planning.cost_matrix(world.planning_spec(scenario), targets, vehicles, speeds)
    for keep in (True, False):
        ctx = Context(fields_in_memory_bytes=None if keep else 0)
        times, planned = plan(mission, ctx, PlanStats())
        n = len(targets)
        off = ~np.eye(n + len(vehicles), n, dtype=bool)
        np.testing.assert_array_equal(times[:, off], pure.times[:, off])
        for p, plan_ in enumerate(planned):
            fields = plan_.field_of(list(range(n)))
            for j in range(n):
                a = planning.route(plan_.graph(), fields, j, vehicles[0])
                b = planning.route(pure.graphs[p], pure.fields[p], j, vehicles[0])
                np.testing.assert_array_equal(a.points, b.points)
                np.testing.assert_array_equal(a.eta, b.eta)
                np.testing.assert_array_equal(a.heading, b.heading)
            # The first legs leave the vehicles on their forward fields, as the rows do.
            mine = pure.origin_vehicles(p)
            out = plan_.field_of(list(range(len(mine))), "from")
            origins = pure.origins[p]
            assert origins is not None
            for i, k in enumerate(mine):
                for j in range(n):
                    a = planning.route_from(plan_.graph(), out, i, targets[j])
                    b = planning.route_from(pure.graphs[p], origins, i, targets[j])
                    np.testing.assert_array_equal(a.points, b.points)
                    assert a.travel_time == b.travel_time == times[p, n + k, j]


def test_moving_a_vehicle_plans_one_forward_search_not_every_target() -> None:
    # The any-angle rows out of a vehicle's start come from its own forward field, so a job
    # that only moves a vehicle plans that one field (and, streaming, its first leg's), and
    # answers exactly as the same job on an empty cache.
    import copy

    request = {"scenario": small_scenario(), "algorithm": "dtaa"}
    moved = copy.deepcopy(request)
    x, y = moved["scenario"]["vehicles"][0]["position"]
    moved["scenario"]["vehicles"][0]["position"] = [x + 3.0, y]
    for budget in (None, 0):  # keeps its fields / streams
        store = cache.MemoryStore()
        execute(request, Context(store=store, fields_in_memory_bytes=budget))
        got = execute(moved, Context(store=store, fields_in_memory_bytes=budget))["result"]
        rt = got["summary"]["runtime_s"]
        assert rt["fields_computed"] == 1, rt  # the moved vehicle's forward search
        assert rt["fields_replanned"] <= (1 if budget == 0 else 0), rt
        fresh = execute(moved, Context(fields_in_memory_bytes=budget))["result"]
        assert got["features"] == fresh["features"]
        assert fresh["summary"]["runtime_s"]["fields_computed"] > 1


class _StoreFanout:
    """Plays the other workers of a fan-out in this process: plans every batch with the
    helper job's own code into the shared store and never calls ``local``, so the parent
    must take every output from the store."""

    def __init__(self, store: cache.Store) -> None:
        self.store = store

    def compute(self, inputs, speed, items, task, local, outputs) -> None:  # type: ignore[no-untyped-def]
        from driftfleet.schemas.scenario import PlanningInputs
        from driftfleet.workers.pipeline.batches import plan_items
        from driftfleet.workers.pipeline.graphs import build_graph_cached

        spec = world.planning_spec(PlanningInputs.model_validate(inputs), None)
        graph, _ = build_graph_cached(inputs, spec, speed, self.store)
        for start in range(0, len(items), 2):
            plan_items(
                graph, cache.graph_key(inputs, speed), items[start : start + 2], task, self.store
            )


def test_remote_batches_with_twin_vehicles_and_targets_give_the_local_result() -> None:
    # Two vehicles at one start and two targets at one point share their fields but not
    # their legs: the parent must find every leg the helpers left, for each of them.
    scenario = small_scenario()
    scenario["vehicles"][1]["position"] = scenario["vehicles"][0]["position"]
    scenario["vehicles"][1]["speed"] = scenario["vehicles"][0]["speed"]
    scenario["vehicles"][1]["capability"] = scenario["vehicles"][0]["capability"]
    twin = dict(scenario["targets"][0], id="T1-twin")
    scenario["targets"].append(twin)
    request = {"scenario": scenario, "algorithm": "greedy"}
    alone = execute(request, Context(fields_in_memory_bytes=0))["result"]
    store = cache.MemoryStore()
    shared = execute(
        request, Context(store=store, fanout=_StoreFanout(store), fields_in_memory_bytes=0)
    )["result"]
    assert shared["features"] == alone["features"]
    routes = shared["summary"]["routes"]
    assert routes[scenario["vehicles"][0]["id"]] and routes[scenario["vehicles"][1]["id"]]
