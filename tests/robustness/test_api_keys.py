"""API keys: with DRIFTFLEET_API_KEYS set every /v1 route but health needs X-API-Key (401
otherwise), and a job is visible only to the key that created it (404 to any other)."""

from __future__ import annotations

import inspect
from typing import Any

import pytest
from driftfleet.service import security
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings, get_settings
from fastapi.testclient import TestClient

from tests.helpers.processes import start_worker, stop, wait_status
from tests.helpers.scenarios import matrix_scenario

A, B = {"X-API-Key": "key-alpha"}, {"X-API-Key": "key-bravo"}
REQUEST = {"scenario": matrix_scenario(), "algorithm": "greedy"}


@pytest.fixture(params=["embedded", "rq"])
def keyed(request: pytest.FixtureRequest) -> Any:
    """A keyed app on both backends (RQ with a real worker process)."""
    if request.param == "embedded":
        settings = Settings(redis_url=None, api_keys=" key-alpha, key-bravo ")
        with TestClient(create_app(settings)) as c:
            yield c
        return
    settings = request.getfixturevalue("rq_settings").model_copy(
        update={"api_keys": "key-alpha,key-bravo"}
    )
    worker = start_worker(settings, "keys-worker")
    try:
        with TestClient(create_app(settings)) as c:
            yield c
    finally:
        stop(worker)


def test_keys_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DRIFTFLEET_API_KEYS", "one, two,,")
    get_settings.cache_clear()
    try:
        assert get_settings().keys == ("one", "two")
    finally:
        get_settings.cache_clear()


def test_routes_need_a_valid_key(keyed: TestClient) -> None:
    for headers in (None, {"X-API-Key": "wrong"}, {"X-API-Key": ""}, {"X-API-Key": "key-alph"}):
        r = keyed.post("/v1/jobs", json=REQUEST, headers=headers)
        assert r.status_code == 401, (headers, r.text)
        assert r.headers["WWW-Authenticate"] == "ApiKey"
        assert keyed.get("/v1/jobs/0123abcd", headers=headers).status_code == 401
        assert keyed.get("/v1/jobs/0123abcd/result", headers=headers).status_code == 401
    assert keyed.get("/v1/health").status_code == 200  # health stays open


def test_a_job_is_visible_only_to_its_key(keyed: TestClient) -> None:
    r = keyed.post("/v1/jobs", json=REQUEST, headers=A)
    assert r.status_code == 202
    job_id = r.json()["id"]
    assert wait_status(keyed, job_id, timeout=60, headers=A)["status"] == "succeeded"
    assert keyed.get(f"/v1/jobs/{job_id}/result", headers=A).status_code == 200
    for path in (f"/v1/jobs/{job_id}", f"/v1/jobs/{job_id}/result"):
        other = keyed.get(path, headers=B)
        assert other.status_code == 404
        # Indistinguishable from an id that does not exist.
        missing = keyed.get(path.replace(job_id, "f" * 32), headers=B)
        assert other.json()["message"].replace(job_id, "f" * 32) == missing.json()["message"]


def test_open_when_no_keys() -> None:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        job_id = c.post("/v1/jobs", json=REQUEST).json()["id"]
        assert wait_status(c, job_id)["status"] == "succeeded"
        # A key sent to an open service is ignored, not an error.
        assert c.get(f"/v1/jobs/{job_id}", headers=A).status_code == 200


def test_keys_are_compared_in_constant_time() -> None:
    source = inspect.getsource(security.check_key)
    assert "hmac.compare_digest" in source
    # Every key is compared, whichever matches: no early exit that would leak which one.
    assert "break" not in source and "return owner_of" in source
    with pytest.raises(Exception) as info:
        security.check_key("nope", ("a", "b"))
    assert getattr(info.value, "status_code", None) == 401
    assert security.check_key("b", ("a", "b")) == security.owner_of("b")
    assert security.owner_of("b") != "b"  # jobs store a digest, never the key
