"""The SDK's exception tree, shaped like the anthropic / openai SDKs.

::

    DriftFleetError
    ├── APIError                      (something went wrong talking to the API)
    │   ├── APIStatusError            (the API answered 4xx / 5xx)
    │   │   ├── BadRequestError               400
    │   │   ├── AuthenticationError           401
    │   │   ├── NotFoundError                 404
    │   │   ├── ConflictError                 409
    │   │   ├── PayloadTooLargeError          413
    │   │   ├── UnprocessableEntityError      422
    │   │   ├── RateLimitError                429
    │   │   └── InternalServerError           >= 500
    │   │       └── ServiceUnavailableError   503
    │   ├── APIConnectionError        (no answer at all)
    │   │   └── APITimeoutError
    │   └── APIResponseValidationError (a 2xx answer that breaks the contract)
    ├── JobFailedError                (the job ran and failed; carries ErrorInfo)
    └── JobTimeoutError               (wait() gave up; also a builtin TimeoutError)
"""

from __future__ import annotations

from typing import Any

import httpx
from pydantic import ValidationError

from driftfleet_client.models import ErrorInfo, ErrorResponse, JobStatus

__all__ = [
    "APIConnectionError",
    "APIError",
    "APIResponseValidationError",
    "APIStatusError",
    "APITimeoutError",
    "AuthenticationError",
    "BadRequestError",
    "ConflictError",
    "DriftFleetError",
    "InternalServerError",
    "JobFailedError",
    "JobTimeoutError",
    "NotFoundError",
    "PayloadTooLargeError",
    "RateLimitError",
    "ServiceUnavailableError",
    "UnprocessableEntityError",
    "status_error",
]


class DriftFleetError(Exception):
    """Base of every exception the SDK raises on purpose."""


class APIError(DriftFleetError):
    """A request to the API did not produce a usable answer.

    Attributes
    ----------
    message : str
        Human-readable reason.
    request : httpx.Request
        The request that failed (the last attempt, when retried).
    body : object or None
        The decoded JSON body (or text) of the answer, if there was one.
    """

    def __init__(self, message: str, request: httpx.Request, *, body: object | None) -> None:
        super().__init__(message)
        self.message = message
        self.request = request
        self.body = body


class APIStatusError(APIError):
    """The API answered with a 4xx or 5xx status.

    Attributes
    ----------
    status_code : int
        The HTTP status.
    response : httpx.Response
        The full answer, headers included.
    error : ErrorResponse or None
        The API's error body (``code``, ``message``, ``path``...), None when the answer was
        not one (e.g. a proxy's HTML page).
    code : str or None
        Shortcut for ``error.code``, e.g. ``not_ready``, ``job_not_found``.
    path : list
        Shortcut for ``error.path``: where in the request the culprit is.
    """

    def __init__(self, message: str, *, response: httpx.Response, body: object | None) -> None:
        super().__init__(message, response.request, body=body)
        self.response = response
        self.status_code = response.status_code
        self.error: ErrorResponse | None = _error_response(body)
        self.code: str | None = self.error.code if self.error else None
        self.path: list[str | int] = self.error.path if self.error else []


class BadRequestError(APIStatusError):
    """400: the request was malformed."""


class AuthenticationError(APIStatusError):
    """401: the ``X-API-Key`` header was missing or wrong."""


class NotFoundError(APIStatusError):
    """404: no such job (or route)."""


class ConflictError(APIStatusError):
    """409: the job is not in a state that allows this, e.g. its result is not ready."""


class PayloadTooLargeError(APIStatusError):
    """413: the request body exceeds the service's limit."""


class UnprocessableEntityError(APIStatusError):
    """422: the request failed validation.

    Attributes
    ----------
    errors : list of dict
        FastAPI-style entries ``{"loc": [...], "msg": str, "type": str}``, one per culprit
        (the body's ``detail``); ``loc`` is the path inside the request, e.g. ``["body",
        "scenario", "targets", 3]``. ``path`` is the first culprit's, from the request root.
    """

    def __init__(self, message: str, *, response: httpx.Response, body: object | None) -> None:
        super().__init__(message, response=response, body=body)
        detail = body.get("detail") if isinstance(body, dict) else None
        self.errors: list[dict[str, Any]] = (
            [e for e in detail if isinstance(e, dict)] if isinstance(detail, list) else []
        )


class RateLimitError(APIStatusError):
    """429: too many requests; retried automatically, raised once retries run out."""


class InternalServerError(APIStatusError):
    """5xx: the service failed."""


class ServiceUnavailableError(InternalServerError):
    """503: the service (or its Redis) is unavailable; retried automatically."""


class APIConnectionError(APIError):
    """No answer arrived: the connection was refused, dropped, or could not be made."""

    def __init__(self, request: httpx.Request, message: str | None = None) -> None:
        super().__init__(message or "Connection error.", request, body=None)


class APITimeoutError(APIConnectionError):
    """The request timed out (connecting, sending, or waiting for the answer)."""

    def __init__(self, request: httpx.Request) -> None:
        super().__init__(request, "Request timed out.")


class APIResponseValidationError(APIError):
    """A successful answer whose body does not match the wire schema.

    Attributes
    ----------
    response : httpx.Response
        The offending answer.
    status_code : int
        Its HTTP status.
    """

    def __init__(self, message: str, *, response: httpx.Response, body: object | None) -> None:
        super().__init__(message, response.request, body=body)
        self.response = response
        self.status_code = response.status_code


class JobFailedError(DriftFleetError):
    """The job ran and failed, e.g. a target is unreachable.

    Attributes
    ----------
    job_id : str
        The failed job.
    error : schemas.ErrorInfo
        ``code``, ``message`` and ``path`` (where in the request the culprit is).
    """

    def __init__(self, job_id: str, error: ErrorInfo) -> None:
        where = ".".join(str(p) for p in error.path)
        at = f" (at {where})" if where else ""
        super().__init__(f"job {job_id} failed: {error.code}: {error.message}{at}")
        self.job_id = job_id
        self.error = error

    @property
    def code(self) -> str:
        """Shortcut for ``error.code``."""
        return self.error.code

    @property
    def path(self) -> list[str | int]:
        """Shortcut for ``error.path``."""
        return self.error.path


class JobTimeoutError(DriftFleetError, TimeoutError):
    """``wait()`` (or ``solve()``) gave up before the job finished; the job keeps running.

    Attributes
    ----------
    job_id : str
        The unfinished job; poll it again later with ``status()``.
    last_status : schemas.JobStatus or None
        The last status seen.
    """

    def __init__(self, job_id: str, timeout: float, last_status: JobStatus | None) -> None:
        state = f" (last status {last_status.status.value})" if last_status else ""
        super().__init__(f"job {job_id} did not finish within {timeout} s{state}")
        self.job_id = job_id
        self.timeout = timeout
        self.last_status = last_status


_BY_STATUS: dict[int, type[APIStatusError]] = {
    400: BadRequestError,
    401: AuthenticationError,
    404: NotFoundError,
    409: ConflictError,
    413: PayloadTooLargeError,
    422: UnprocessableEntityError,
    429: RateLimitError,
    503: ServiceUnavailableError,
}


def _error_response(body: object | None) -> ErrorResponse | None:
    """The API's error model, tolerating members a newer service adds."""
    if not isinstance(body, dict):
        return None
    try:
        return ErrorResponse.model_validate(body, extra="allow")
    except ValidationError:
        return None


def _message(response: httpx.Response, body: object | None) -> str:
    """A one-line reason: the API's ``code`` and ``message``, else whatever the body says."""
    error = _error_response(body)
    if error is not None:
        reason = f"{error.code}: {error.message}"
    elif isinstance(body, dict) and body.get("detail"):
        reason = str(body["detail"])  # a FastAPI app that is not driftfleet, say
    else:
        reason = str(body) if body else response.reason_phrase
    return f"{response.status_code} {response.reason_phrase}: {reason}"


def status_error(response: httpx.Response) -> APIStatusError:
    """Build the exception that matches an error answer's status.

    Parameters
    ----------
    response : httpx.Response
        An answer with status >= 400, already read.

    Returns
    -------
    APIStatusError
        The most specific subclass for the status (not raised, so callers can chain it).
    """
    try:
        body: object | None = response.json()
    except ValueError:
        body = response.text or None
    cls = _BY_STATUS.get(response.status_code)
    if cls is None:
        cls = InternalServerError if response.status_code >= 500 else APIStatusError
    return cls(_message(response, body), response=response, body=body)
