"""Large job bodies are validated in worker processes, with the same answers as small ones,
and a bounded number at a time (one more is 503 with Retry-After)."""

from __future__ import annotations

import asyncio
import json

import pytest
from driftfleet.schemas.jobs import JobRequest
from driftfleet.service.bodies import INLINE_MAX_BYTES, BodyValidator
from driftfleet.service.errors import ServiceError
from driftfleet.service.settings import Settings
from fastapi.exceptions import RequestValidationError

from tests.robustness.test_large_bodies import large_request


@pytest.fixture(scope="module")
def body() -> bytes:
    data = large_request(INLINE_MAX_BYTES * 3)
    assert len(data) > INLINE_MAX_BYTES
    return data


def test_large_bodies_in_processes_bounded(body: bytes) -> None:
    validator = BodyValidator(Settings(redis_url=None, validation_processes=1, validation_queue=0))

    async def two_at_once() -> list[object]:
        return await asyncio.gather(
            validator.validate(body), validator.validate(body), return_exceptions=True
        )

    try:
        text, refused = asyncio.run(two_at_once())
        # The canonical text is the validated request, as the job's payload.
        assert isinstance(text, str)
        assert JobRequest.model_validate_json(text) == JobRequest.model_validate_json(body)
        assert isinstance(refused, ServiceError) and refused.status_code == 503
        assert int((refused.headers or {})["Retry-After"]) > 0
        # The slot is free again.
        assert isinstance(asyncio.run(validator.validate(body)), str)

        # Invalid large bodies get the same error paths as small ones.
        data = json.loads(body)
        data["scenario"]["targets"][1]["position"] = [5000, 10]
        with pytest.raises(RequestValidationError) as info:
            asyncio.run(validator.validate(json.dumps(data).encode()))
        locs = [e["loc"] for e in info.value.errors()]
        assert ["body", "scenario", "targets", 1, "position"] in locs, locs
        with pytest.raises(RequestValidationError) as info:
            asyncio.run(validator.validate(body[:-10]))
        assert info.value.errors()[0]["type"] == "json_invalid"
    finally:
        validator.close()
