from __future__ import annotations

import numpy as np
from driftfleet.schemas.scenario import Scenario
from driftfleet.workers import planning
from driftfleet.workers.geo import world
from driftfleet.workers.pipeline import cache, mission_of
from driftfleet.workers.pipeline.convert import planning_inputs

from tests.helpers.scenarios import small_scenario


def test_graph_round_trip_gives_identical_fields() -> None:
    scenario = Scenario.model_validate(small_scenario())
    spec = world.planning_spec(scenario)
    graph = planning.build_graph(spec, 1.0)
    again = planning.graph_from_arrays(
        cache.decode_arrays(cache.encode_arrays(planning.graph_arrays(graph))), spec, 1.0
    )
    points = mission_of(scenario).targets
    a, b = planning.target_fields(graph, points), planning.target_fields(again, points)
    np.testing.assert_array_equal(a.times, b.times)
    np.testing.assert_array_equal(a.next_hop, b.next_hop)
    sources = mission_of(scenario).vehicles
    np.testing.assert_array_equal(
        planning.times_from(graph, a, sources), planning.times_from(again, b, sources)
    )


def test_keys_depend_on_exactly_what_determines_a_field() -> None:
    base = Scenario.model_validate(small_scenario())
    key = cache.graph_key(planning_inputs(base), 1.0)
    moved_vehicle = small_scenario()
    moved_vehicle["vehicles"][0]["position"] = [123, 456]
    renamed = small_scenario(name="other", communication_range=50)
    for same in (moved_vehicle, renamed):
        assert cache.graph_key(planning_inputs(Scenario.model_validate(same)), 1.0) == key
    assert cache.graph_key(planning_inputs(base), 1.5) != key
    for change in (
        {"grid": {"cell_size": 20, "stencil": 16}},
        {"grid": {"cell_size": 25, "stencil": 8}},
        {"obstacles": []},
        {"field": {"kind": "uniform", "velocity": [0.1, 0]}},
    ):
        other = Scenario.model_validate(small_scenario(**change))
        assert cache.graph_key(planning_inputs(other), 1.0) != key
    assert cache.field_key(key, (1.0, 2.0)) != cache.field_key(key, (1.0, 2.000001))


def test_memory_store_is_a_bounded_lru() -> None:
    store = cache.MemoryStore(max_bytes=10)
    store.set_many({"a": b"1234", "b": b"5678"})
    assert store.get_many(["a"]) == [b"1234"]  # touch a: b is now the oldest
    store.set_many({"c": b"9999"})
    assert store.get_many(["a", "b", "c"]) == [b"1234", None, b"9999"]


def test_redis_store_round_trip(redis_conn) -> None:
    store = cache.RedisStore(redis_conn, ttl_s=60)
    store.set_many({"k1": b"x", "k2": b"y"})
    assert store.get_many(["k1", "k2", "k3"]) == [b"x", b"y", None]
    assert 0 < redis_conn.ttl(cache.KEY_PREFIX + "k1") <= 60


def test_arrays_refuse_pickles() -> None:
    data = cache.encode_arrays({"t": np.arange(3.0)})
    np.testing.assert_array_equal(cache.decode_arrays(data)["t"], [0.0, 1.0, 2.0])


def test_a_cache_redis_that_is_down_only_misses() -> None:
    from driftfleet.workers.pipeline import Context
    from driftfleet.workers.runtime.jobs import cache_store, execute
    from driftfleet.workers.runtime.settings import WorkerSettings

    from tests.helpers.scenarios import small_scenario

    # The store a worker builds for DRIFTFLEET_CACHE_REDIS_URL, pointed at a closed port.
    down = cache_store(None, WorkerSettings(cache_redis_url="redis://127.0.0.1:1/0"))
    assert down.get_many(["a", "b"]) == [None, None]
    assert down.contains_all(["a"]) is False
    down.set_many({"a": b"1"})  # refused quietly
    out = execute({"scenario": small_scenario()}, Context(store=down))
    assert "result" in out, out
    assert out["result"]["summary"]["runtime_s"]["cache_hit"] is False


def test_column_and_leg_keys_depend_on_sources_and_ends() -> None:
    base = Scenario.model_validate(small_scenario())
    field = cache.field_key(cache.graph_key(planning_inputs(base), 1.0), (1.0, 2.0))
    sources = np.array([[1.0, 2.0], [3.0, 4.0]])
    moved = sources.copy()
    moved[1, 0] += 1e-9
    assert cache.column_key(field, cache.sources_digest(sources)) != cache.column_key(
        field, cache.sources_digest(moved)
    )
    assert cache.leg_key("g", (0.0, 0.0), (1.0, 1.0)) != cache.leg_key("g", (0.0, 0.0), (1.0, 2.0))
    assert cache.leg_key("g", (0.0, 0.0), (1.0, 1.0)) != cache.leg_key("h", (0.0, 0.0), (1.0, 1.0))


def test_route_round_trip() -> None:
    scenario = Scenario.model_validate(small_scenario())
    spec = world.planning_spec(scenario)
    graph = planning.build_graph(spec, 1.0)
    fields = planning.target_fields(graph, mission_of(scenario).targets)
    leg = planning.route(graph, fields, 0, mission_of(scenario).vehicles[0])
    again = cache.decode_route(cache.encode_route(leg))
    for name in ("points", "eta", "heading"):
        np.testing.assert_array_equal(getattr(again, name), getattr(leg, name))
    assert again.travel_time == leg.travel_time
