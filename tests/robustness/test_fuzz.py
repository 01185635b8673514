"""Schemathesis against the app's own OpenAPI document: no 5xx, and every response (status
code, content type, headers, body) conforms to what the document declares.

The app runs the RQ backend on the test Redis with no worker, so accepted jobs just wait in a
queue of their own (a generated scenario may be as large as the limits allow; nothing plans it).
Two documents are fuzzed: the open service, and one with API keys, where schemathesis also
checks that requests without the key are refused.

Excluded check: ``positive_data_acceptance`` (the document cannot express cross-field rules
such as unique ids, so schema-valid data may rightly get 422). ``negative_data_rejection`` runs:
numbers, integers and booleans are strict in the schemas, so data the document forbids is
refused rather than coerced.
"""

from __future__ import annotations

import uuid
from typing import Any

import pytest
import schemathesis
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from hypothesis import HealthCheck, settings
from schemathesis.checks import positive_data_acceptance

from tests.helpers.processes import TEST_REDIS_URL

KEY = "fuzz-key-1"
MAX_EXAMPLES = 40
EXCLUDED = [positive_data_acceptance]


def _app(**extra: Any) -> Any:
    return create_app(
        Settings(redis_url=TEST_REDIS_URL, queue_name=f"fuzz-{uuid.uuid4().hex[:8]}", **extra)
    )


open_schema = schemathesis.openapi.from_asgi("/openapi.json", _app())
keyed_schema = schemathesis.openapi.from_asgi("/openapi.json", _app(api_keys=f"{KEY},other"))


@pytest.fixture(autouse=True)
def _clean_redis(redis_conn: Any) -> None:
    """Empties the test database before and after (accepted jobs pile up in it)."""


@open_schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_open_api_conforms(case: Any) -> None:
    response = case.call_and_validate(excluded_checks=EXCLUDED)
    assert response.status_code < 500


@keyed_schema.parametrize()
@settings(max_examples=MAX_EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))
def test_keyed_api_conforms(case: Any) -> None:
    response = case.call_and_validate(headers={"X-API-Key": KEY}, excluded_checks=EXCLUDED)
    assert response.status_code < 500


def test_documents_match_the_configuration() -> None:
    from fastapi.testclient import TestClient

    open_doc = TestClient(_app()).get("/openapi.json").json()
    keyed_doc = TestClient(_app(api_keys=KEY)).get("/openapi.json").json()
    post_open = open_doc["paths"]["/v1/jobs"]["post"]
    post_keyed = keyed_doc["paths"]["/v1/jobs"]["post"]
    assert "security" not in post_open and "401" not in post_open["responses"]
    assert post_keyed["security"] == [{"APIKeyHeader": []}] and "401" in post_keyed["responses"]
    assert "security" not in keyed_doc["paths"]["/v1/health"]["get"]
    for code in ("202", "400", "409", "413", "422", "503"):
        assert code in post_open["responses"], code
    # The operations schemathesis fuzzes include listing and canceling, keyed or not.
    for method, path in (("get", "/v1/jobs"), ("delete", "/v1/jobs/{job_id}")):
        assert "401" in keyed_doc["paths"][path][method]["responses"]
        assert "503" in open_doc["paths"][path][method]["responses"]
