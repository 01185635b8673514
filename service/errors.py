"""The API's one error model: every non-2xx answer is an `ErrorResponse` (code, message, path).

Routes raise `ServiceError`; the handlers installed by `install_error_handlers` turn it, FastAPI's
own HTTP and validation errors and Redis failures into that body. `error_json` serves the raw
ASGI layers (the body-size limit) that answer before any route runs.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Mapping, Sequence
from typing import Any

from driftfleet.schemas.jobs import ErrorResponse
from driftfleet.workers.errors import issues_message
from driftfleet_client.models import ErrorCode
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import OutOfMemoryError, ReadOnlyError
from redis.exceptions import TimeoutError as RedisTimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect

logger = logging.getLogger(__name__)

CODE_BY_STATUS = {
    400: "bad_request",
    401: "unauthorized",
    404: "not_found",
    405: "method_not_allowed",
    408: "body_timeout",
    409: "conflict",
    413: "payload_too_large",
    415: "unsupported_encoding",
    422: "invalid_input",
    429: "rate_limited",
    503: "queue_unavailable",
}
"""The code of an error raised without one (FastAPI's router 404 and 405, for instance)."""

DESCRIPTIONS = {
    400: "Body not decodable",
    401: "Missing or invalid X-API-Key (only when keys are configured)",
    404: "Unknown job (or another key's)",
    409: "Conflict with the job's state",
    413: "Request body over the configured limit",
    422: "Invalid request: path and detail name each culprit",
    503: "Queue (Redis) unreachable; retry after Retry-After seconds",
}


class ServiceError(Exception):
    """An error answer: HTTP status, stable code, message, and the request path at fault."""

    def __init__(
        self,
        status: int,
        code: str,
        message: str,
        path: Sequence[str | int] = (),
        headers: Mapping[str, str] | None = None,
        **extra: Any,
    ) -> None:
        super().__init__(message)
        self.status_code, self.code, self.message = status, code, message
        self.path, self.headers, self.extra = list(path), dict(headers or {}), extra


def error_body(
    code: str, message: str, path: Sequence[str | int] = (), **extra: Any
) -> dict[str, Any]:
    """The JSON of an `ErrorResponse`, validated so no handler can drift from the model."""
    return ErrorResponse(code=code, message=message, path=list(path), **extra).model_dump(
        mode="json", exclude_none=True
    )


def error_json(code: str, message: str) -> bytes:
    """An error body as bytes, for ASGI middleware that answers before FastAPI does."""
    return json.dumps(error_body(code, message)).encode()


def responses(
    *statuses: int, descriptions: Mapping[int, str] | None = None
) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` declaring `ErrorResponse` for each status (``descriptions``
    overrides the default wording)."""
    wording = {**DESCRIPTIONS, **(descriptions or {})}
    return {status: {"model": ErrorResponse, "description": wording[status]} for status in statuses}


async def refuse_unknown_query(request: Request) -> None:
    """A route dependency: a query parameter the route does not declare is a 422 (as unknown
    body members are), not silently ignored, so a misspelt ``limt=5`` cannot go unnoticed."""
    route = request.scope.get("route")
    if getattr(route, "dependant", None) is None:
        return
    known: set[str] = set()
    pending = [route.dependant]  # type: ignore[union-attr]
    while pending:  # the route's parameters and those of its dependencies
        dependant = pending.pop()
        known |= {param.alias for param in dependant.query_params}
        pending += dependant.dependencies
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        raise ServiceError(
            422,
            "invalid_input",
            f"unknown query parameter {unknown[0]!r}",
            ["query", unknown[0]],
            detail=[
                {
                    "loc": ["query", name],
                    "msg": "unknown query parameter",
                    "type": "extra_forbidden",
                }
                for name in unknown
            ],
        )


def _answer(
    status: int, body: dict[str, Any], headers: Mapping[str, str] | None = None
) -> JSONResponse:
    return JSONResponse(body, status_code=status, headers=dict(headers or {}))


def _where(loc: Sequence[str | int]) -> list[str | int]:
    """A validation loc as a request path: body fields from the request's root, like job
    errors (``["scenario", "targets", 3]``); query and header names keep their prefix."""
    return list(loc[1:]) if loc and loc[0] == "body" else list(loc)


def _allowed(request: Request) -> str:
    """Every method of the path, from the OpenAPI document: Starlette names only those of the
    first route on the path, and GET and POST /v1/jobs are two routes."""
    methods: set[str] = set()
    for template, operations in request.app.openapi().get("paths", {}).items():
        pattern = re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(template))
        if re.fullmatch(pattern, request.url.path):
            methods |= {method.upper() for method in operations}
    if "GET" in methods:
        methods.add("HEAD")  # Starlette answers HEAD wherever it answers GET
    return ", ".join(sorted(methods))


def install_error_handlers(app: FastAPI, retry_after_s: int) -> None:
    """Make every error the app can produce an `ErrorResponse`."""

    @app.exception_handler(ServiceError)
    async def service_error(request: Request, exc: ServiceError) -> JSONResponse:
        return _answer(
            exc.status_code, error_body(exc.code, exc.message, exc.path, **exc.extra), exc.headers
        )

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = CODE_BY_STATUS.get(exc.status_code, f"http_{exc.status_code}")
        message = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        headers = dict(exc.headers or {})
        if exc.status_code == 405:
            headers["Allow"] = _allowed(request)
        return _answer(exc.status_code, error_body(code, message), headers)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        # Echoing inputs back can be large (a whole field grid); keep loc, msg and type.
        issues = [
            {"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()
        ]
        path = _where(issues[0]["loc"]) if issues else []
        message = issues_message([{**e, "loc": _where(e["loc"])} for e in issues])
        return _answer(422, error_body("invalid_input", message, path, detail=issues))

    @app.exception_handler(ClientDisconnect)
    async def gone(request: Request, exc: ClientDisconnect) -> Response:
        # The client left (or its connection was shed, service.connections) while its body
        # was read: nobody reads an answer, and this is no server fault to log.
        return Response(status_code=400, headers={"Connection": "close"})

    @app.exception_handler(ArithmeticError)
    async def arithmetic(request: Request, exc: ArithmeticError) -> JSONResponse:
        # Validation turns every out-of-range input into a 422 first: an ArithmeticError that
        # reaches here is the server's fault, logged with its traceback.
        logger.error("%s %s failed", request.method, request.url.path, exc_info=exc)
        return _answer(500, error_body(ErrorCode.internal_error, "internal server error"))

    async def unavailable(request: Request, exc: Exception) -> JSONResponse:
        return _answer(
            503,
            error_body(
                "queue_unavailable", f"job queue unavailable ({type(exc).__name__}); retry later"
            ),
            {"Retry-After": str(retry_after_s)},
        )

    # Unreachable, timing out, out of memory (noeviction) or read-only: all mean "not now".
    for error in (RedisConnectionError, RedisTimeoutError, OutOfMemoryError, ReadOnlyError):
        app.add_exception_handler(error, unavailable)
