"""The SDK's response models against the served OpenAPI document: same fields, same required
ones, same JSON Schema per property (so a server-side change of a response model that the SDK
does not share shows up here)."""

from __future__ import annotations

from typing import Any

import driftfleet_client.models as sdk
import pytest
from driftfleet.service.app import create_app
from driftfleet.service.settings import Settings
from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

RESPONSE_MODELS = [
    sdk.ErrorInfo,
    sdk.ErrorResponse,
    sdk.ValidationIssue,
    sdk.JobAccepted,
    sdk.JobStatus,
    sdk.JobList,
    sdk.JobLinks,
    sdk.Health,
    sdk.Runtime,
    sdk.Summary,
    sdk.TimeModel,
    sdk.Point,
    sdk.LineString,
    sdk.RouteProperties,
    sdk.IdleVehicleProperties,
    sdk.TargetProperties,
    sdk.Feature,
    sdk.FeatureCollection,
    sdk.DatasetInfo,
]


@pytest.fixture(scope="module")
def components() -> dict[str, Any]:
    app = create_app(Settings(redis_url=None))
    return app.openapi()["components"]["schemas"]


def sdk_schemas(models: list[type[BaseModel]]) -> dict[str, Any]:
    _, top = models_json_schema(
        [(m, "serialization") for m in models], ref_template="#/components/schemas/{model}"
    )
    return top["$defs"]


@pytest.mark.parametrize("model", RESPONSE_MODELS, ids=lambda m: m.__name__)
def test_sdk_model_is_the_served_component(
    model: type[BaseModel], components: dict[str, Any]
) -> None:
    served = components[model.__name__]
    ours = sdk_schemas([model])[model.__name__]
    assert set(ours["properties"]) == set(served["properties"])
    assert set(ours.get("required", [])) == set(served.get("required", []))
    for name, prop in ours["properties"].items():
        # FastAPI leaves defaults out of response schemas; they do not constrain an answer.
        ours_prop = {k: v for k, v in prop.items() if k != "default"}
        served_prop = {k: v for k, v in served["properties"][name].items() if k != "default"}
        assert ours_prop == served_prop, f"{model.__name__}.{name}"


def test_every_response_of_the_api_is_an_sdk_model(components: dict[str, Any]) -> None:
    app = create_app(Settings(redis_url=None))
    refs = set()
    for path in app.openapi()["paths"].values():
        for operation in path.values():
            for response in operation.get("responses", {}).values():
                for media in response.get("content", {}).values():
                    ref = media.get("schema", {}).get("$ref")
                    if ref:
                        refs.add(ref.rsplit("/", 1)[1])
    known = {m.__name__ for m in RESPONSE_MODELS} | {"HTTPValidationError"}
    assert refs and refs <= known, refs - known
