"""Where a job runs (`Context`), what its planning did (`PlanStats`), and the fan-out it may use.

The pipeline runs the same in an RQ worker, in the embedded executor and in the CLI; what
differs is the context: where fields are cached, how progress is reported and whether field
chunks may be fanned out to other workers.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from driftfleet.workers.errors import DeadlineExceededError, timeout_message
from driftfleet.workers.geo.datasets import DatasetStore
from driftfleet.workers.pipeline import cache
from driftfleet.workers.pipeline.batches import Item

COST_MATRIX_SHARE = 0.5
"""Part of the progress bar given to path planning (the rest goes to the assignment)."""


class Fanout(Protocol):
    """Runs batches of items, possibly on other workers, which leave their outputs (matrix
    lines, fields, legs: see `batches.plan_items`) in the store; ``local`` runs a batch here and
    ``outputs`` names the store keys a finished batch has left."""

    def compute(
        self,
        planning_inputs: dict[str, Any],
        speed: float,
        items: list[Item],
        task: dict[str, Any],
        local: Callable[[list[Item]], None],
        outputs: Callable[[list[Item]], list[str]],
    ) -> None: ...


@dataclass
class Context:
    """Where a job runs. ``deadline`` (time.monotonic) makes the job stop at its next progress
    report once passed: the embedded executor's threads cannot be killed, so jobs check.
    ``datasets`` holds the current datasets a scenario's ``dataset`` field may name."""

    store: cache.Store = field(default_factory=cache.MemoryStore)
    datasets: DatasetStore | None = None
    progress: Callable[[float], None] = lambda fraction: None
    fanout: Fanout | None = None
    deadline: float | None = None
    timeout_s: float | None = None
    fields_in_memory_bytes: int | None = None  # None: FIELDS_IN_MEMORY_BYTES

    def report(self, fraction: float) -> None:
        if self.deadline is not None and time.monotonic() > self.deadline:
            raise DeadlineExceededError(timeout_message(self.timeout_s))
        self.progress(fraction)


@dataclass
class PlanStats:
    fields_computed: int = 0
    fields_reused: int = 0
    fields_replanned: int = 0
    graphs_built: int = 0
    cache_bytes: int = 0
    seconds: float = 0.0
