"""Python SDK of the driftfleet API: sync and async clients, typed errors, retries.

Needs only httpx, pydantic and tqdm (``pip install ./clients`` installs the distribution
``driftfleet-client``), so mission tools can use it without numpy, scipy, PyVRP or FastAPI.

Examples
--------
>>> from driftfleet_client import DriftFleetClient, JobFailedError
>>> with DriftFleetClient("http://127.0.0.1:8000") as client:  # doctest: +SKIP
...     try:
...         routes = client.solve({"targets": [...], "vehicles": [...], "field": {...}})
...     except JobFailedError as exc:
...         print(exc.code, exc.path)
"""

from driftfleet_client._client import (
    API_KEY_ENV,
    BASE_URL_ENV,
    DEFAULT_BASE_URL,
    DEFAULT_POLL_INTERVAL,
    DEFAULT_TIMEOUT,
    AsyncDriftFleetClient,
    DriftFleetClient,
)
from driftfleet_client._exceptions import (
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
from driftfleet_client._retry import DEFAULT_MAX_RETRIES, RetryPolicy, parse_retry_after
from driftfleet_client.models import (
    ALGORITHMS,
    OBJECTIVES,
    DatasetInfo,
    ErrorCode,
    ErrorInfo,
    ErrorResponse,
    Feature,
    FeatureCollection,
    Health,
    JobAccepted,
    JobList,
    JobState,
    JobStatus,
    Summary,
    ValidationIssue,
)

__all__ = [
    "ALGORITHMS",
    "API_KEY_ENV",
    "BASE_URL_ENV",
    "DEFAULT_BASE_URL",
    "DEFAULT_MAX_RETRIES",
    "DEFAULT_POLL_INTERVAL",
    "DEFAULT_TIMEOUT",
    "OBJECTIVES",
    "APIConnectionError",
    "APIError",
    "APIResponseValidationError",
    "APIStatusError",
    "APITimeoutError",
    "AsyncDriftFleetClient",
    "AuthenticationError",
    "BadRequestError",
    "ConflictError",
    "DatasetInfo",
    "DriftFleetClient",
    "DriftFleetError",
    "ErrorCode",
    "ErrorInfo",
    "ErrorResponse",
    "Feature",
    "FeatureCollection",
    "Health",
    "InternalServerError",
    "JobAccepted",
    "JobFailedError",
    "JobList",
    "JobState",
    "JobStatus",
    "JobTimeoutError",
    "NotFoundError",
    "PayloadTooLargeError",
    "RateLimitError",
    "RetryPolicy",
    "ServiceUnavailableError",
    "Summary",
    "UnprocessableEntityError",
    "ValidationIssue",
    "parse_retry_after",
]
