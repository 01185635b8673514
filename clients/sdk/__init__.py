"""Python SDK of the driftfleet API: sync and async clients, typed errors, retries.

Imports only httpx, tqdm and `schemas`, so mission tools can use it without numpy, scipy or
FastAPI.

Examples
--------
>>> from clients.sdk import DriftFleetClient, JobFailedError
>>> with DriftFleetClient("http://127.0.0.1:8000") as client:  # doctest: +SKIP
...     try:
...         routes = client.solve({"targets": [...], "vehicles": [...], "field": {...}})
...     except JobFailedError as exc:
...         print(exc.code, exc.path)
"""

from clients.sdk._client import (
    API_KEY_ENV,
    BASE_URL_ENV,
    DEFAULT_BASE_URL,
    DEFAULT_POLL_INTERVAL,
    DEFAULT_TIMEOUT,
    AsyncDriftFleetClient,
    DriftFleetClient,
)
from clients.sdk._exceptions import (
    APIConnectionError,
    APIError,
    APIResponseValidationError,
    APIStatusError,
    APITimeoutError,
    AuthenticationError,
    BadRequestError,
    ConflictError,
    DriftFleetError,
    InternalServerError,
    JobFailedError,
    JobTimeoutError,
    NotFoundError,
    PayloadTooLargeError,
    RateLimitError,
    ServiceUnavailableError,
    UnprocessableEntityError,
)
from clients.sdk._retry import DEFAULT_MAX_RETRIES, RetryPolicy, parse_retry_after

__all__ = [
    "API_KEY_ENV",
    "BASE_URL_ENV",
    "DEFAULT_BASE_URL",
    "DEFAULT_MAX_RETRIES",
    "DEFAULT_POLL_INTERVAL",
    "DEFAULT_TIMEOUT",
    "APIConnectionError",
    "APIError",
    "APIResponseValidationError",
    "APIStatusError",
    "APITimeoutError",
    "AsyncDriftFleetClient",
    "AuthenticationError",
    "BadRequestError",
    "ConflictError",
    "DriftFleetClient",
    "DriftFleetError",
    "InternalServerError",
    "JobFailedError",
    "JobTimeoutError",
    "NotFoundError",
    "PayloadTooLargeError",
    "RateLimitError",
    "RetryPolicy",
    "ServiceUnavailableError",
    "UnprocessableEntityError",
    "parse_retry_after",
]
