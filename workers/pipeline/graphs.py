"""The planner's graph of one (world, speed): one per process, then the shared store.

Looked up in this process first, then (stencil graphs) in the store, so other workers and
later jobs load it instead of rebuilding the edge weights.
"""

from __future__ import annotations

from typing import Any

from driftfleet.workers import planning
from driftfleet.workers.pipeline import cache


def build_graph_cached(
    inputs: dict[str, Any], spec: planning.PlanningSpec, speed: float, store: cache.Store
) -> tuple[planning.Planner, bool]:
    """The planner's graph for (spec, speed) and whether it had to be built.

    Looked up in this process first, then (stencil graphs) in the store, so other workers and
    later jobs load it instead of rebuilding the edge weights, and built and stored only when
    both miss. The any-angle planner has no edge weights to save: it is rebuilt from the
    raster (a prefix sum) in every process.
    """
    key = cache.graph_key(inputs, speed)
    graph = _GRAPHS.get(key)
    if graph is not None:
        return graph, False
    if spec.planner != "stencil":
        graph = planning.build_planner(spec, speed)
        _GRAPHS.clear()
        _GRAPHS[key] = graph
        return graph, False  # a prefix sum, not path planning: a cache hit stays a hit
    (data,) = store.get_many([key])
    built = data is None
    if data is None:
        graph = planning.build_graph(spec, speed)
        store.set_many({key: cache.encode_arrays(planning.graph_arrays(graph))})
    else:
        graph = planning.graph_from_arrays(cache.decode_arrays(data), spec, speed)
    _GRAPHS.clear()  # keep one: graphs can be large and a worker serves one scenario at a time
    _GRAPHS[key] = graph
    return graph, built


_GRAPHS: dict[str, planning.Planner] = {}


def has_graph(key: str) -> bool:
    """Whether this process holds the graph with cache key ``key`` (its one-graph cache)."""
    return key in _GRAPHS


def clear_graphs() -> None:
    """Forget this process's graph (benchmarks and tests that need a cold start)."""
    _GRAPHS.clear()


def held_graph(key: str) -> planning.Planner | None:
    """The graph with cache key ``key`` if this process holds it."""
    return _GRAPHS.get(key)
