"""Every kind of bad input gets a 4xx whose body names the field path and what is wrong (never a
5xx or a traceback); checks that need the planner fail the job with the culprit named, on the
RQ backend with a real worker, and the API stays up."""

from __future__ import annotations

import json
from typing import Any

import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient

from tests.helpers.processes import wait_status
from tests.helpers.scenarios import matrix_scenario, small_scenario


@pytest.fixture(scope="module")
def client() -> Any:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def grid_field(nx: int = 11, ny: int = 11, spacing: float = 100.0) -> dict[str, Any]:
    return {
        "kind": "grid",
        "origin": [0, 0],
        "spacing": spacing,
        "u": [[0.1] * nx for _ in range(ny)],
        "v": [[0.0] * nx for _ in range(ny)],
    }


def body_of(response: Any) -> str:
    text = response.text
    assert "Traceback" not in text and 'File "' not in text, text
    return text


def errors_at(response: Any, loc: list[Any]) -> list[dict[str, Any]]:
    """The 422 entries whose path is ``loc`` (relative to the request body)."""
    assert response.status_code == 422, response.text
    body_of(response)
    out = []
    for e in response.json()["detail"]:
        path = e["loc"][1:] if e["loc"][:1] == ["body"] else e["loc"]
        if path[: len(loc)] == loc:
            out.append(e)
    assert out, (loc, response.json()["detail"])
    return out


def post(client: TestClient, scenario: dict[str, Any], **extra: Any) -> Any:
    return client.post("/v1/jobs", json={"scenario": scenario, **extra})


def with_field(field: dict[str, Any]) -> dict[str, Any]:
    s = small_scenario()
    s["field"] = field
    return s


S = ["scenario"]


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_tokens(client: TestClient, token: str) -> None:
    text = json.dumps({"scenario": small_scenario()}).replace("[200, 800]", f"[{token}, 800]", 1)
    assert token in text
    r = client.post("/v1/jobs", content=text, headers={"content-type": "application/json"})
    (e,) = errors_at(r, [*S, "targets", 0, "position", 0])
    assert "finite" in e["msg"]


def test_ragged_field_grid(client: TestClient) -> None:
    field = grid_field()
    field["u"][3] = field["u"][3][:-1]
    (e,) = errors_at(post(client, with_field(field)), [*S, "field", "grid", "u", 3])
    assert "row 3 of u has 10 values" in e["msg"]


def test_wrongly_sized_field_grid(client: TestClient) -> None:
    field = grid_field()
    field["v"] = field["v"][:-1]
    (e,) = errors_at(post(client, with_field(field)), [*S, "field", "grid", "v"])
    assert "v has 10 rows, u has 11" in e["msg"]


def test_field_grid_not_covering_the_region(client: TestClient) -> None:
    (e,) = errors_at(post(client, with_field(grid_field(nx=5))), [*S, "field"])
    assert "covers" in e["msg"]


def test_grid_over_the_cell_limit(client: TestClient) -> None:
    s = small_scenario()
    s["region"] = {"x_min": 0, "y_min": 0, "x_max": 100_000, "y_max": 100_000}
    (e,) = errors_at(post(client, s), [*S, "grid", "cell_size"])
    assert "exceed the limit" in e["msg"]


@pytest.mark.parametrize(("kind", "index", "ident"), [("targets", 2, "T3"), ("vehicles", 1, "V2")])
def test_position_outside_the_region(client: TestClient, kind: str, index: int, ident: str) -> None:
    s = small_scenario()
    s[kind][index]["position"] = [5000, 5]
    (e,) = errors_at(post(client, s), [*S, kind, index, "position"])
    assert ident in e["msg"] and "outside the region" in e["msg"]


@pytest.mark.parametrize("kind", ["targets", "vehicles"])
def test_duplicate_ids(client: TestClient, kind: str) -> None:
    s = small_scenario()
    s[kind][1]["id"] = s[kind][0]["id"]
    (e,) = errors_at(post(client, s), [*S, kind, 1, "id"])
    assert repr(s[kind][0]["id"]) in e["msg"] and "already used" in e["msg"]


def test_target_id_equal_to_a_vehicle_id(client: TestClient) -> None:
    s = small_scenario()
    s["vehicles"][0]["id"] = "T1"
    errors_at(post(client, s), [*S, "vehicles", 0, "id"])


def test_capability_no_vehicle_has(client: TestClient) -> None:
    s = small_scenario()
    s["targets"][1]["demands"] = ["A", "Z"]
    (e,) = errors_at(post(client, s), [*S, "targets", 1, "demands", 1])
    assert "'Z'" in e["msg"] and "T2" in e["msg"]


@pytest.mark.parametrize("speed", [0, -1.5])
def test_speed_not_positive(client: TestClient, speed: float) -> None:
    s = small_scenario()
    s["vehicles"][2]["speed"] = speed
    (e,) = errors_at(post(client, s), [*S, "vehicles", 2, "speed"])
    assert "greater than 0" in e["msg"]


@pytest.mark.parametrize("stencil", [4, 12, 64, "16"])
def test_stencil_not_allowed(client: TestClient, stencil: Any) -> None:
    s = small_scenario()
    s["grid"]["stencil"] = stencil
    (e,) = errors_at(post(client, s), [*S, "grid", "stencil"])
    assert "8" in e["msg"] and "16" in e["msg"] and "32" in e["msg"]


def test_cost_matrix_negative_entry(client: TestClient) -> None:
    s = matrix_scenario()
    s["cost_matrix"]["times"][0][1] = -3
    (e,) = errors_at(post(client, s), [*S, "cost_matrix", "times", 0, 1])
    assert "greater than or equal to 0" in e["msg"]


def test_cost_matrix_missing_entry(client: TestClient) -> None:
    s = matrix_scenario()
    s["cost_matrix"]["times"][1] = s["cost_matrix"]["times"][1][:2]
    (e,) = errors_at(post(client, s), [*S, "cost_matrix", "times", 1])
    assert "row 1 has 2 entries, expected 3" in e["msg"]


def test_cost_matrix_missing_row(client: TestClient) -> None:
    s = matrix_scenario()
    s["cost_matrix"]["times"] = s["cost_matrix"]["times"][:2]
    (e,) = errors_at(post(client, s), [*S, "cost_matrix", "times"])
    assert "2 rows, nodes has 3" in e["msg"]


def test_cost_matrix_missing_node(client: TestClient) -> None:
    s = matrix_scenario()
    s["cost_matrix"] = {"nodes": ["T1", "V1"], "times": [[0, 1], [1, 0]]}
    (e,) = errors_at(post(client, s), [*S, "cost_matrix", "nodes"])
    assert "T2" in e["msg"]


def test_cost_matrix_non_finite_entry(client: TestClient) -> None:
    text = json.dumps({"scenario": matrix_scenario()}).replace("[12, 0, 14]", "[NaN, 0, 14]")
    r = client.post("/v1/jobs", content=text, headers={"content-type": "application/json"})
    errors_at(r, [*S, "cost_matrix", "times", 1, 0])


def test_tiny_cell_size_is_422_not_500(client: TestClient) -> None:
    s = small_scenario()
    s["grid"]["cell_size"] = 5e-324  # the cell count overflows to infinity
    r = post(client, s)
    assert r.status_code == 422, r.text
    body_of(r)


def test_malformed_json_is_4xx(client: TestClient) -> None:
    for raw in (b'{"scenario": ', b"\xff\xfe{", b"[1, 2]", b"null"):
        r = client.post("/v1/jobs", content=raw, headers={"content-type": "application/json"})
        assert 400 <= r.status_code < 500, (raw, r.status_code)
        body_of(r)


# --- checks that need the planner: the job fails naming the culprit (RQ + a real worker) ---


def walled_in() -> dict[str, Any]:
    s = small_scenario()
    s["grid"]["cell_size"] = 10
    s["obstacles"] = [  # 10 m walls boxing in T4 at (850, 850)
        {"kind": "rectangle", "x": [800, 810], "y": [800, 900]},
        {"kind": "rectangle", "x": [890, 900], "y": [800, 900]},
        {"kind": "rectangle", "x": [800, 900], "y": [800, 810]},
        {"kind": "rectangle", "x": [800, 900], "y": [890, 900]},
    ]
    return s


def in_obstacle(kind: str, index: int) -> dict[str, Any]:
    s = small_scenario()
    s[kind][index]["position"] = [410, 400]  # inside the obstacle [400, 420] x [350, 500]
    return s


def disconnected() -> dict[str, Any]:
    s = small_scenario()
    s["communication_range"] = 400  # V1 (100,100) and V3 (300,400) hear each other; V2 alone
    return s


JOB_TIME_CASES = [
    (
        "target_in_obstacle",
        in_obstacle("targets", 2),
        "dtaa",
        ["scenario", "targets", 2, "position"],
        "planning_error",
        ["T3", "obstacle"],
    ),
    (
        "vehicle_in_obstacle",
        in_obstacle("vehicles", 2),
        "dtaa",
        ["scenario", "vehicles", 2, "position"],
        "planning_error",
        ["V3", "obstacle"],
    ),
    (
        "unreachable_demand",
        walled_in(),
        "dtaa",
        ["scenario", "targets", 3, "demands", 0],
        "unreachable",
        ["T4", "'A'"],
    ),
    (
        "disconnected_network",
        disconnected(),
        "dtaa",
        ["scenario", "communication_range"],
        "assignment_error",
        ["disconnected", "[V1, V3]", "[V2]"],
    ),
]


@pytest.fixture(scope="module")
def rq_jobs() -> Any:
    """Submit every job-time case at once to the RQ backend, one real worker, collect ends."""
    import uuid

    from redis import Redis

    from tests.helpers.processes import TEST_REDIS_URL, start_worker, stop

    conn = Redis.from_url(TEST_REDIS_URL)
    settings = Settings(redis_url=TEST_REDIS_URL, queue_name=f"val-{uuid.uuid4().hex[:8]}")
    worker = start_worker(settings, f"val-{uuid.uuid4().hex[:6]}")
    try:
        with TestClient(create_app(settings)) as client:
            ids = {}
            for name, scenario, algorithm, *_ in JOB_TIME_CASES:
                r = client.post("/v1/jobs", json={"scenario": scenario, "algorithm": algorithm})
                assert r.status_code == 202, r.text
                ids[name] = r.json()["id"]
            ends = {name: wait_status(client, job_id, timeout=120) for name, job_id in ids.items()}
            results = {name: client.get(f"/v1/jobs/{ids[name]}/result") for name in ids}
            # The API is still up and a good job still succeeds after all of those.
            ok = client.post("/v1/jobs", json={"scenario": matrix_scenario()}).json()["id"]
            good = wait_status(client, ok, timeout=60)
            yield ends, results, good
    finally:
        stop(worker)
        conn.flushdb()
        conn.close()


@pytest.mark.parametrize(
    ("name", "path", "code", "fragments"),
    [(c[0], c[3], c[4], c[5]) for c in JOB_TIME_CASES],
    ids=[c[0] for c in JOB_TIME_CASES],
)
def test_job_time_checks_fail_the_job_naming_the_culprit(
    rq_jobs: Any, name: str, path: list, code: str, fragments: list[str]
) -> None:
    ends, results, good = rq_jobs
    status = ends[name]
    assert status["status"] == "failed", status
    assert status["error"]["path"] == path, status
    assert status["error"]["code"] == code, status
    for fragment in fragments:
        assert fragment in status["error"]["message"], status["error"]["message"]
    assert "Traceback" not in status["error"]["message"]
    result = results[name]
    assert result.status_code == 409 and result.json()["job_status"] == "failed"
    assert good["status"] == "succeeded"
