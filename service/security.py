"""Optional API keys: with ``DRIFTFLEET_API_KEYS`` set, /v1 job routes need ``X-API-Key``."""

from __future__ import annotations

import hashlib
import hmac
from typing import Annotated

from driftfleet.service.errors import ServiceError
from driftfleet.service.settings import Settings
from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader

API_KEY_HEADER = APIKeyHeader(name="X-API-Key", auto_error=False, description="API key")
REFUSED = {"WWW-Authenticate": "ApiKey", "Connection": "close"}
"""A refused request's body is never read (routes check the key before the body), so its
connection cannot carry another request."""


def owner_of(key: str) -> str:
    """Jobs remember a digest of their creator's key, never the key itself."""
    return hashlib.sha256(key.encode()).hexdigest()[:32]


def check_key(given: str | None, keys: tuple[str, ...]) -> str | None:
    """The owner id for a valid key; None when keys are off. Every key is compared, each in
    constant time, so the response time does not tell which key (or prefix) was close."""
    if not keys:
        return None
    if given is None:
        raise ServiceError(
            401,
            "missing_api_key",
            "missing X-API-Key header",
            ["header", "X-API-Key"],
            headers=REFUSED,
        )
    matched = False
    for key in keys:
        matched |= hmac.compare_digest(given.encode(), key.encode())
    if not matched:
        raise ServiceError(
            401, "invalid_api_key", "invalid API key", ["header", "X-API-Key"], headers=REFUSED
        )
    return owner_of(given)


async def _owner(
    request: Request, key: Annotated[str | None, Security(API_KEY_HEADER)]
) -> str | None:
    # async: the check is a few microseconds of hashing, so it runs on the event loop. A sync
    # dependency would queue every request for the threadpool, and a burst of slow requests
    # (2,000 trickled bodies) would make /v1/health wait behind them for seconds.
    settings: Settings = request.app.state.settings
    return check_key(key, settings.keys)


Owner = Annotated[str | None, Depends(_owner)]
