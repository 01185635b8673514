"""Small scenarios for the tests (fresh dicts each call, so a test may change its copy)."""

from __future__ import annotations

from typing import Any


def small_scenario(**overrides: Any) -> dict[str, Any]:
    """Four targets, two capabilities, three vehicles (two speeds) in the paper's field."""
    from driftfleet.schemas import examples

    scenario = examples.small_scenario()
    scenario.update(overrides)
    return scenario


def matrix_scenario() -> dict[str, Any]:
    """Two targets and one vehicle with a caller-given cost matrix: no planning at all."""
    from driftfleet.schemas import examples

    return examples.matrix_scenario()
