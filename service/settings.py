"""Service and worker settings from the environment (``DRIFTFLEET_*`` and ``REDIS_URL``)."""

from __future__ import annotations

from functools import lru_cache

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from schemas import limits

DEFAULT_QUEUE = "driftfleet"
DEFAULT_JOB_TIMEOUT_S = 600
DEFAULT_RESULT_TTL_S = 24 * 3600
DEFAULT_FAILURE_TTL_S = 7 * 24 * 3600
DEFAULT_RETRY_MAX = 2
DEFAULT_RETRY_INTERVAL_S = 1
DEFAULT_REDIS_TIMEOUT_S = 0.5
DEFAULT_RETRY_AFTER_S = 5


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="DRIFTFLEET_", extra="ignore")

    redis_url: str | None = Field(
        None,
        validation_alias=AliasChoices("REDIS_URL", "DRIFTFLEET_REDIS_URL"),
        description="RQ queue Redis; unset = embedded in-process executor",
    )
    api_keys: str = Field("", description="Comma-separated API keys; empty = open")
    max_body_bytes: int = Field(limits.DEFAULT_MAX_BODY_BYTES, gt=0)
    queue_name: str = DEFAULT_QUEUE
    job_timeout_s: int = Field(DEFAULT_JOB_TIMEOUT_S, gt=0)
    result_ttl_s: int = Field(DEFAULT_RESULT_TTL_S, gt=0)
    failure_ttl_s: int = Field(DEFAULT_FAILURE_TTL_S, gt=0)
    retry_max: int = Field(DEFAULT_RETRY_MAX, ge=0)
    retry_interval_s: int = Field(DEFAULT_RETRY_INTERVAL_S, ge=0)
    redis_timeout_s: float = Field(DEFAULT_REDIS_TIMEOUT_S, gt=0)
    retry_after_s: int = Field(DEFAULT_RETRY_AFTER_S, gt=0)
    cache_ttl_s: int = Field(7 * 24 * 3600, gt=0)
    embedded_workers: int = Field(1, gt=0, le=32)
    fanout_min_cells: int = Field(
        40_000, gt=0, description="Free cells from which a cost matrix is split into chunk jobs"
    )
    fanout_chunk_targets: int = Field(8, gt=0, description="Targets per fan-out chunk job")

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k.strip() for k in self.api_keys.split(",") if k.strip())


@lru_cache
def get_settings() -> Settings:
    """Settings read once per process; tests call ``get_settings.cache_clear()``."""
    return Settings()
