"""Fields that change in time (DESIGN 2c "Time"): ``times`` on uniform, linear and grid fields,
one value per time; instants become seconds after start_time; without ``times`` a field is
exactly what it was. Bad input names its field, through the models and through the API."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import pytest
from driftfleet.schemas.scenario import PlanningInputs, Scenario, field_seconds
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from fastapi.testclient import TestClient
from pydantic import ValidationError

from driftfleet import limits
from tests.conftest import small_scenario

UNIFORM = {
    "kind": "uniform",
    "velocity": [[0.1, 0.0], [0.3, -0.2], [0.0, 0.1]],
    "times": [0, 600, 1800],
}
LINEAR = {
    "kind": "linear",
    "gradient": [[[3e-4, 2e-4], [-2e-4, 3e-4]], [[0, 0], [0, 0]]],
    "offset": [[0.1, 0], [0, 0.1]],
    "times": [0, 3600],
}
ROWS = [[0.0, 0.1, 0.2], [0.3, 0.4, 0.5], [0.6, 0.7, 0.8]]
GRID = {
    "kind": "grid",
    "origin": [0, 0],
    "spacing": 500,
    "u": [ROWS, [[-x for x in row] for row in ROWS]],
    "v": [[[0.0] * 3] * 3, [[0.1] * 3] * 3],
    "times": [0, 900],
}


def with_field(field: dict[str, Any], **top: Any) -> dict[str, Any]:
    return small_scenario(field=copy.deepcopy(field), **top)


def errors_of(scenario: dict[str, Any]) -> list[tuple[tuple[Any, ...], str, str]]:
    with pytest.raises(ValidationError) as err:
        Scenario.model_validate(scenario)
    return [(tuple(e["loc"]), e["type"], e["msg"]) for e in err.value.errors()]


@pytest.mark.parametrize(
    "field",
    [
        {"kind": "uniform", "velocity": [0.3, -0.1]},
        {"kind": "linear", "gradient": [[3e-4, 2e-4], [-2e-4, 3e-4]], "offset": [0.1, 0]},
        {"kind": "grid", "origin": [0, 0], "spacing": 500, "u": ROWS, "v": ROWS},
    ],
    ids=["uniform", "linear", "grid"],
)
def test_a_field_without_times_is_what_it_was(field: dict[str, Any]) -> None:
    s = Scenario.model_validate(with_field(field))
    assert s.field is not None and s.field.times is None and field_seconds(s.field) is None
    dumped = s.model_dump(mode="json")["field"]
    assert dumped.pop("times") is None
    assert {k: dumped[k] for k in field} == field
    again = Scenario.model_validate(s.model_dump(mode="json"))
    assert again.field == s.field


@pytest.mark.parametrize(
    ("field", "loc", "kind"),
    [
        (
            {"kind": "uniform", "velocity": [1, "a"]},
            ("field", "uniform", "velocity", 1),
            "float_type",
        ),
        ({"kind": "uniform", "velocity": [0.1]}, ("field", "uniform", "velocity", 1), "missing"),
        (
            {"kind": "uniform", "velocity": [0, 2e3]},
            ("field", "uniform", "velocity", 1),
            "less_than_equal",
        ),
        (
            {"kind": "linear", "gradient": [[0, 0], [0, "x"]]},
            ("field", "linear", "gradient", 1, 1),
            "float_type",
        ),
        (
            {"kind": "grid", "spacing": 500, "u": [[0, 0], [0]], "v": [[0, 0], [0, 0]]},
            ("field", "grid", "u", 1),
            "too_short",
        ),
        (
            {"kind": "grid", "spacing": 500, "u": [[0, 0], [0, 0, 0]], "v": [[0, 0], [0, 0]]},
            ("field", "grid", "u", 1),
            "ragged_grid",
        ),
    ],
)
def test_old_mistakes_keep_their_paths(
    field: dict[str, Any], loc: tuple[Any, ...], kind: str
) -> None:
    found = errors_of(with_field(field))
    assert (found[0][0], found[0][1]) == (loc, kind), found


def test_uniform_linear_grid_with_times_hold_one_value_per_time() -> None:
    u = Scenario.model_validate(with_field(UNIFORM)).field
    assert field_seconds(u) == (0.0, 600.0, 1800.0)  # type: ignore[arg-type]
    assert u.velocity == [(0.1, 0.0), (0.3, -0.2), (0.0, 0.1)]  # type: ignore[union-attr]
    lin = Scenario.model_validate(with_field(LINEAR)).field
    assert lin.gradient[1] == ((0, 0), (0, 0)) and lin.offset[1] == (0, 0.1)  # type: ignore[union-attr]
    grid = Scenario.model_validate(with_field(GRID)).field
    assert grid.u[1][2][0] == -0.6 and grid.extent == (0, 0, 1000, 1000)  # type: ignore[union-attr]
    # A dump validates again to the same field (times stay seconds).
    s = Scenario.model_validate(with_field(GRID))
    assert Scenario.model_validate(s.model_dump(mode="json")).field == s.field


def test_linear_offset_may_be_omitted_with_times() -> None:
    field = {k: v for k, v in LINEAR.items() if k != "offset"}
    s = Scenario.model_validate(with_field(field))
    assert s.field is not None and s.field.offset == [(0.0, 0.0)] * 2  # type: ignore[union-attr]
    again = Scenario.model_validate(s.model_dump(mode="json"))
    assert again.field == s.field


def test_one_time_is_accepted() -> None:
    s = Scenario.model_validate(
        with_field({"kind": "uniform", "velocity": [[0.2, 0.1]], "times": [0]})
    )
    assert s.field is not None and field_seconds(s.field) == (0.0,)


def test_instants_become_seconds_after_start_time() -> None:
    field = dict(UNIFORM, times=["2026-06-01T06:00:00Z", "2026-06-01T08:10:00+02:00", 1800])
    s = Scenario.model_validate(with_field(field, start_time="2026-06-01T05:50:00Z"))
    assert s.field is not None and field_seconds(s.field) == (600.0, 1200.0, 1800.0)
    again = Scenario.model_validate(s.model_dump(mode="json"))
    assert again.field is not None and field_seconds(again.field) == (600.0, 1200.0, 1800.0)


def test_instants_need_start_time() -> None:
    field = dict(UNIFORM, times=[0, "2026-06-01T06:00:00Z", 1800])
    found = errors_of(with_field(field))
    assert found == [
        (("field", "times", 1), "needs_start_time", "an RFC 3339 instant needs start_time")
    ]


@pytest.mark.parametrize(
    ("field", "loc", "code", "words"),
    [
        (
            dict(UNIFORM, times=[0, 600]),
            ("field", "velocity"),
            "per_time",
            "has 3 values, expected 2",
        ),
        (
            dict(UNIFORM, velocity=[[0.1, 0.0]] * 2),
            ("field", "velocity"),
            "per_time",
            "velocity has 2 values, expected 3: one per time",
        ),
        (dict(UNIFORM, velocity=[0.1, 0.0]), ("field", "velocity"), "per_time", "a list of [u, v]"),
        (dict(UNIFORM, times=[0, 600, 600]), ("field", "times", 2), "times_order", "not after"),
        (
            dict(UNIFORM, times=[0, 1800, 600]),
            ("field", "times", 2),
            "times_order",
            "must increase",
        ),
        (
            {k: v for k, v in UNIFORM.items() if k != "times"},
            ("field", "velocity"),
            "needs_times",
            "times",
        ),
        (
            dict(LINEAR, offset=[0.1, 0]),
            ("field", "offset"),
            "per_time",
            "one per time (expected 2)",
        ),
        (
            dict(LINEAR, gradient=LINEAR["gradient"][:1]),
            ("field", "gradient"),
            "per_time",
            "expected 2",
        ),
        (
            dict(GRID, times=[0, 900, 1800]),
            ("field", "u"),
            "per_time",
            "u has 2 values, expected 3: one per time",
        ),
    ],
)
def test_times_and_values_must_agree(
    field: dict[str, Any], loc: tuple[Any, ...], code: str, words: str
) -> None:
    found = errors_of(with_field(field))
    assert any(f[0] == loc and f[1] == code and words in f[2] for f in found), found


@pytest.mark.parametrize(
    ("change", "loc", "code"),
    [
        (
            {"u": [ROWS, [[0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]]},
            ("field", "grid", "u", 1, 1),
            "ragged_grid",
        ),
        ({"v": [ROWS, ROWS[:2]]}, ("field", "grid", "v", 1), "grid_shape"),
        ({"v": [ROWS]}, ("field", "grid", "v"), "grid_shape"),
        ({"v": ROWS}, ("field", "grid", "v"), "grid_shape"),
    ],
)
def test_a_grid_per_time_is_one_shape_at_every_time(
    change: dict[str, Any], loc: tuple[Any, ...], code: str
) -> None:
    found = errors_of(with_field({**GRID, **change}))
    assert (found[0][0], found[0][1]) == (loc, code), found


def test_a_grid_per_time_must_cover_the_region() -> None:
    found = errors_of(with_field(dict(GRID, spacing=100)))
    assert found[0][:2] == (("field",), "field_coverage")


def test_grid_nodes_times_times_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(limits, "MAX_FIELD_TIME_NODES", 17)  # 3 x 3 nodes at 2 times: 18
    found = errors_of(with_field(GRID))
    assert found[0][:2] == (("field", "grid", "u"), "too_many_nodes") and "18" in found[0][2]


def test_times_are_bounded() -> None:
    n = limits.MAX_FIELD_TIMES + 1
    field = {"kind": "uniform", "velocity": [[0.0, 0.0]] * n, "times": list(range(n))}
    found = errors_of(with_field(field))
    assert {f[0] for f in found} == {
        ("field", "uniform", "velocity"),
        ("field", "uniform", "times"),
    }
    assert {f[1] for f in found} == {"too_long"}


def test_a_dataset_read_in_time_needs_start_time() -> None:
    field = {"kind": "dataset", "id": "0" * 64, "time": "varying"}
    found = errors_of(small_scenario(field=field, origin=[4.3, 43.2]))
    assert found[0][:2] == (("start_time",), "needs_start_time") and "varying" in found[0][2]
    s = Scenario.model_validate(
        small_scenario(field=field, origin=[4.3, 43.2], start_time="2024-06-01T00:00:00Z")
    )
    assert s.field is not None and s.field.varying  # type: ignore[union-attr]


def test_planning_inputs_normalise_their_field_times_too() -> None:
    # The map page rebuilds the field from the request as sent (instants and all).
    inputs = {
        k: v
        for k, v in with_field(dict(UNIFORM, times=["2026-06-01T06:00:00Z", 1200, 1800])).items()
        if k in ("region", "grid", "field", "obstacles")
    }
    p = PlanningInputs.model_validate({**inputs, "start_time": "2026-06-01T05:50:00Z"})
    assert field_seconds(p.field) == (600.0, 1200.0, 1800.0)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="needs start_time"):
        PlanningInputs.model_validate(inputs)


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(Settings(redis_url=None))) as c:
        yield c


def test_the_api_names_the_field_that_is_wrong(client: TestClient) -> None:
    bad = with_field(dict(UNIFORM, times=[0, 600]))
    answer = client.post("/v1/jobs", json={"scenario": bad})
    assert answer.status_code == 422, answer.text
    body = answer.json()
    assert body["path"] == ["scenario", "field", "velocity"]
    assert (
        "scenario.field.velocity: velocity has 3 values, expected 2: one per time"
        in body["message"]
    )
    bad = with_field(dict(GRID, u=[ROWS, [[0.0, 0.0, 0.0], [0.0, 0.0], [0.0, 0.0, 0.0]]]))
    answer = client.post("/v1/jobs", json={"scenario": bad})
    assert answer.status_code == 422
    assert answer.json()["path"] == ["scenario", "field", "grid", "u", 1, 1]
    answer = client.post(
        "/v1/jobs", json={"scenario": with_field(dict(UNIFORM, times=[0, 600, 60]))}
    )
    assert answer.status_code == 422 and answer.json()["path"] == ["scenario", "field", "times", 2]
    dataset = {"kind": "dataset", "id": "0" * 64, "time": "varying"}
    answer = client.post(
        "/v1/jobs", json={"scenario": small_scenario(field=dataset, origin=[4.3, 43.2])}
    )
    assert answer.status_code == 422 and answer.json()["path"] == ["scenario", "start_time"]


@pytest.mark.parametrize("field", [UNIFORM, LINEAR, GRID], ids=["uniform", "linear", "grid"])
def test_the_api_accepts_fields_with_times(client: TestClient, field: dict[str, Any]) -> None:
    answer = client.post("/v1/jobs", json={"scenario": with_field(field)})
    assert answer.status_code == 202, answer.text


def test_the_openapi_document_states_the_shapes_and_limits(client: TestClient) -> None:
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for kind in ("UniformField", "LinearField", "GridField"):
        times = schemas[kind]["properties"]["times"]["anyOf"][0]
        assert times["maxItems"] == limits.MAX_FIELD_TIMES and times["minItems"] == 1
        assert "times" not in schemas[kind].get("required", [])
    velocity = schemas["UniformField"]["properties"]["velocity"]["anyOf"]
    assert velocity[0]["maxItems"] == 2 and velocity[1]["items"]["maxItems"] == 2
    assert velocity[1]["maxItems"] == limits.MAX_FIELD_TIMES
    u = schemas["GridField"]["properties"]["u"]["anyOf"]
    assert u[1]["items"]["maxItems"] == limits.MAX_FIELD_NODES_PER_AXIS
    assert (
        f"{limits.MAX_FIELD_TIME_NODES:,}"
        in schemas["GridField"]["properties"]["times"]["description"]
    )
    time = schemas["DatasetField"]["properties"]["time"]["description"]
    assert '"varying"' in time and f"{limits.MAX_FIELD_TIMES:,}" in time
