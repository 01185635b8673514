"""When to resend a request and how long to wait first.

The policy is pure (no I/O, no sleeping) so the sync and async clients share it and tests can
check it directly.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from datetime import UTC, datetime
from email.utils import parsedate_to_datetime

import httpx

DEFAULT_MAX_RETRIES = 3
DEFAULT_INITIAL_DELAY = 0.5
"""Seconds before the first retry when the server gives no ``Retry-After``."""
DEFAULT_MAX_DELAY = 8.0
"""Cap on the exponential backoff, seconds."""
DEFAULT_JITTER = 0.25
"""Each backoff is shortened by a random fraction up to this, so clients spread out."""
DEFAULT_MAX_RETRY_AFTER = 60.0
"""Cap on a server's ``Retry-After``, so a misconfigured server cannot park us for hours."""
RETRY_STATUSES = frozenset({429, 503})
"""Answers that mean "not now": the service did nothing, so resending is always safe."""

# The request never left this process, so even a non-idempotent POST can be resent: nothing
# on the server can have seen it.
_NEVER_SENT = (httpx.ConnectError, httpx.ConnectTimeout, httpx.PoolTimeout)
# The request may have reached the server; only idempotent methods may be resent.
_MAYBE_SENT = (httpx.TimeoutException, httpx.NetworkError, httpx.RemoteProtocolError)
IDEMPOTENT_METHODS = frozenset({"GET", "HEAD", "OPTIONS", "PUT", "DELETE"})


def parse_retry_after(value: str | None, now: datetime | None = None) -> float | None:
    """Seconds to wait according to a ``Retry-After`` header value.

    Parameters
    ----------
    value : str or None
        The header: delta-seconds (``"2"``, fractions tolerated) or an HTTP date
        (``"Wed, 21 Oct 2015 07:28:00 GMT"``).
    now : datetime, optional
        The current time for HTTP dates (aware, UTC); defaults to the clock.

    Returns
    -------
    float or None
        A non-negative delay, or None when the header is absent or unreadable.

    Examples
    --------
    >>> parse_retry_after("3")
    3.0
    >>> parse_retry_after("soon") is None
    True
    """
    if value is None or not value.strip():
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = parsedate_to_datetime(value)
        except (TypeError, ValueError, IndexError):
            return None
        if when.tzinfo is None:  # RFC 9110 dates are GMT even when the zone is "-0000"
            when = when.replace(tzinfo=UTC)
        seconds = (when - (now or datetime.now(UTC))).total_seconds()
    if not math.isfinite(seconds):
        return None
    return max(seconds, 0.0)


@dataclass(frozen=True)
class RetryPolicy:
    """Exponential backoff with jitter that defers to the server's ``Retry-After``.

    A request is resent at most ``max_retries`` times, when the answer is 429 or 503, or when
    no answer came and resending is safe: always if the connection was never made, and for
    idempotent methods (GET, and a POST with an Idempotency-Key) also when it broke or timed
    out after sending.

    Parameters
    ----------
    max_retries : int
        Resends after the first attempt; 0 disables retrying.
    initial_delay, max_delay : float
        Backoff before retry ``n`` (0-based) is ``min(initial_delay * 2**n, max_delay)``,
        shortened by up to ``jitter`` of itself.
    jitter : float
        In [0, 1].
    max_retry_after : float
        A ``Retry-After`` longer than this is capped to it.
    seed : int or None
        Seeds the jitter, for reproducible delays in tests.
    """

    max_retries: int = DEFAULT_MAX_RETRIES
    initial_delay: float = DEFAULT_INITIAL_DELAY
    max_delay: float = DEFAULT_MAX_DELAY
    jitter: float = DEFAULT_JITTER
    max_retry_after: float = DEFAULT_MAX_RETRY_AFTER
    seed: int | None = None
    retry_statuses: frozenset[int] = field(default=RETRY_STATUSES)

    def __post_init__(self) -> None:
        if self.max_retries < 0:
            raise ValueError(f"max_retries must be >= 0, got {self.max_retries}")
        if not 0 <= self.initial_delay <= self.max_delay:
            raise ValueError("need 0 <= initial_delay <= max_delay")
        if not 0 <= self.jitter <= 1:
            raise ValueError(f"jitter must be in [0, 1], got {self.jitter}")
        if self.max_retry_after < 0:
            raise ValueError("max_retry_after must be >= 0")

    def rng(self) -> random.Random:
        """A fresh random source for the jitter, seeded with ``seed``."""
        return random.Random(self.seed)

    @staticmethod
    def should_retry_exception(
        exc: httpx.TransportError, method: str, *, keyed: bool = False
    ) -> bool:
        """Whether resending after this transport error cannot duplicate work: ``keyed`` says
        the request carries an ``Idempotency-Key``, which makes any method safe to resend."""
        if isinstance(exc, _NEVER_SENT):
            return True
        idempotent = keyed or method.upper() in IDEMPOTENT_METHODS
        return idempotent and isinstance(exc, _MAYBE_SENT)

    def delay(
        self, retry: int, rng: random.Random, response: httpx.Response | None = None
    ) -> float:
        """Seconds to sleep before retry number ``retry`` (0-based).

        Parameters
        ----------
        retry : int
            How many retries were already made.
        rng : random.Random
            Jitter source, from `rng`.
        response : httpx.Response, optional
            The answer that triggered the retry; its ``Retry-After`` wins over the backoff.
        """
        if response is not None:
            after = parse_retry_after(response.headers.get("Retry-After"))
            if after is not None:
                return min(after, self.max_retry_after)
        backoff = min(self.initial_delay * 2.0**retry, self.max_delay)
        return backoff * (1.0 - self.jitter * rng.random())
