"""Queue and worker settings from the environment (``DRIFTFLEET_*`` and ``REDIS_URL``).

What the job layer and the RQ workers need; the API's own settings (keys, body size...) extend
these in `service.settings`, so data and imports flow one way: service -> workers.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_QUEUE = "driftfleet"
DEFAULT_JOB_TIMEOUT_S = 600
DEFAULT_RESULT_TTL_S = 24 * 3600
DEFAULT_FAILURE_TTL_S = 7 * 24 * 3600
DEFAULT_RETRY_MAX = 2
DEFAULT_RETRY_INTERVAL_S = 0
"""Immediate re-enqueue: a non-zero interval goes through RQ's scheduler, whose lock a dead
worker holds for up to 61 s, which would stretch the worker-death bound by as much."""
DEFAULT_REDIS_TIMEOUT_S = 0.5
DEFAULT_WORKER_MONITOR_INTERVAL_S = 10
"""How often a worker refreshes the heartbeat of the job it runs (rq: job_monitoring_interval)."""
DEFAULT_HEARTBEAT_GRACE_S = 10
"""How long past a missed heartbeat a running job is declared abandoned (rq hard-codes 60 s)."""
RQ_TIMEOUT_MARKER = "JobTimeoutException"
"""What RQ's record of a work-horse killed at its job's timeout contains."""
DEFAULT_MAINTENANCE_INTERVAL_S = 5
"""How often workers (idle or busy) look for abandoned jobs (rq: maintenance_interval, 600 s)."""


class ThreadSettings(BaseSettings):
    """``DRIFTFLEET_THREADS``: the threads one job plans with. Unset, each entry point picks
    its default: the machine's cores for ``solve``, ``plot`` and the embedded executor, 1 in
    an RQ worker (workers side by side would otherwise fight over the cores)."""

    model_config = SettingsConfigDict(env_prefix="DRIFTFLEET_", extra="ignore")

    threads: int | None = Field(
        None, ge=1, le=1024, description="Threads one job plans with (unset: per entry point)"
    )

    def threads_or(self, default: int) -> int:
        """The configured count, else ``default``."""
        return self.threads if self.threads is not None else default


class WorkerSettings(ThreadSettings):
    model_config = SettingsConfigDict(env_prefix="DRIFTFLEET_", extra="ignore")

    redis_url: str | None = Field(
        None,
        validation_alias=AliasChoices("REDIS_URL", "DRIFTFLEET_REDIS_URL"),
        description="RQ queue Redis; unset = embedded in-process executor",
    )
    queue_name: str = Field(
        DEFAULT_QUEUE, description="RQ queue the API enqueues to and the workers listen on"
    )
    job_timeout_s: int = Field(
        DEFAULT_JOB_TIMEOUT_S,
        gt=0,
        description="Run time of one attempt; then failed, code timeout, not retried",
    )
    result_ttl_s: int = Field(
        DEFAULT_RESULT_TTL_S, gt=0, description="How long a succeeded job and its result are kept"
    )
    failure_ttl_s: int = Field(
        DEFAULT_FAILURE_TTL_S, gt=0, description="How long a failed job is kept"
    )
    retry_max: int = Field(
        DEFAULT_RETRY_MAX, ge=0, description="More attempts after a crash or a dead worker"
    )
    retry_interval_s: int = Field(
        DEFAULT_RETRY_INTERVAL_S,
        ge=0,
        description="Wait before a retry; 0 re-enqueues at once (else RQ's scheduler, whose "
        "lock a dead worker holds up to 61 s)",
    )
    redis_timeout_s: float = Field(
        DEFAULT_REDIS_TIMEOUT_S,
        gt=0,
        description="Redis connect timeout (API and workers) and the workers' read timeout",
    )
    worker_monitor_interval_s: int = Field(
        DEFAULT_WORKER_MONITOR_INTERVAL_S,
        gt=0,
        le=600,
        description="How often a worker heartbeats the job it runs",
    )
    heartbeat_grace_s: int = Field(
        DEFAULT_HEARTBEAT_GRACE_S,
        gt=0,
        le=3600,
        description="Time past a missed heartbeat after which a running job is abandoned",
    )
    maintenance_interval_s: int = Field(
        DEFAULT_MAINTENANCE_INTERVAL_S,
        gt=0,
        le=3600,
        description="How often every worker, idle or busy, looks for abandoned jobs",
    )
    cache_ttl_s: int = Field(
        7 * 24 * 3600,
        gt=0,
        description="How long cache entries (matrix lines, legs, fields, graphs) live",
    )
    cache_redis_url: str | None = Field(
        None, description="Redis for the field cache (e.g. allkeys-lru); unset = the queue's"
    )
    fanout_min_cells: int = Field(
        40_000, gt=0, description="Free cells from which a cost matrix is split into chunk jobs"
    )
    fanout_chunk_targets: int = Field(8, gt=0, description="Targets per fan-out batch")
    fields_in_memory_bytes: int = Field(
        256 * 1024 * 1024,
        ge=0,
        description="Largest cells x targets x speeds x 12 bytes a job keeps as fields; "
        "above it the job streams (matrix columns only, its legs' fields planned again)",
    )

    dataset_max_nodes: int = Field(
        16_000_000, gt=0, description="Grid nodes of one time/depth slice of any variable"
    )
    dataset_max_variables: int = Field(64, gt=0, description="Variables a NetCDF file may hold")
    dataset_max_dimension: int = Field(
        100_000, gt=0, description="Length of any one dimension of a NetCDF file"
    )
    dataset_max_time_steps: int = Field(
        10_000, gt=0, description="Length of a NetCDF file's time dimension"
    )
    dataset_max_chunk_bytes: int = Field(
        64 * 1024 * 1024, gt=0, description="Decompressed bytes of one HDF5 chunk"
    )

    def dataset_limits(self) -> Any:
        """The `DatasetLimits` these settings set (checked before any NetCDF data is read)."""
        from driftfleet.workers.geo.netcdf_limits import DatasetLimits

        return DatasetLimits(
            max_nodes=self.dataset_max_nodes,
            max_variables=self.dataset_max_variables,
            max_dimension=self.dataset_max_dimension,
            max_time_steps=self.dataset_max_time_steps,
            max_chunk_bytes=self.dataset_max_chunk_bytes,
        )


@lru_cache
def get_worker_settings() -> WorkerSettings:
    """Read once per process (a worker's settings come from its environment)."""
    return WorkerSettings()
