"""The API's settings: the queue and worker settings plus keys, limits and the embedded
executor, from the environment (``DRIFTFLEET_*`` and ``REDIS_URL``)."""

from __future__ import annotations

from functools import lru_cache

from pydantic import Field

from driftfleet import limits
from driftfleet.workers.settings import DEFAULT_REDIS_TIMEOUT_S, WorkerSettings

DEFAULT_RETRY_AFTER_S = 5

__all__ = ["DEFAULT_REDIS_TIMEOUT_S", "DEFAULT_RETRY_AFTER_S", "Settings", "get_settings"]


class Settings(WorkerSettings):
    api_keys: str = Field("", description="Comma-separated API keys; empty = open")
    max_body_bytes: int = Field(limits.DEFAULT_MAX_BODY_BYTES, gt=0)
    max_dataset_bytes: int = Field(limits.DEFAULT_MAX_DATASET_BYTES, gt=0,
                                   description="Largest NetCDF upload to POST /v1/datasets")
    dataset_ttl_s: int = Field(30 * 24 * 3600, gt=0, description="How long Redis keeps a dataset")
    retry_after_s: int = Field(DEFAULT_RETRY_AFTER_S, gt=0)
    embedded_workers: int = Field(1, gt=0, le=32)

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(k.strip() for k in self.api_keys.split(",") if k.strip())


@lru_cache
def get_settings() -> Settings:
    """Settings read once per process; tests call ``get_settings.cache_clear()``."""
    return Settings()
