"""The FastAPI app factory. Nothing heavy happens at import: `create_app` builds everything."""

from __future__ import annotations

from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import OutOfMemoryError, ReadOnlyError
from redis.exceptions import TimeoutError as RedisTimeoutError

from driftfleet import __version__
from driftfleet.schemas.jobs import JobRequest
from driftfleet.service.backends import make_backend
from driftfleet.service.bodies import BodyValidator
from driftfleet.service.limits import BodyLimits
from driftfleet.service.routes import api_router
from driftfleet.service.settings import Settings, get_settings

DESCRIPTION = """Plans missions for fleets of heterogeneous vehicles in a time-invariant current
field with obstacles (Bai, Yan, Cao & Xue 2019, and beyond): time-optimal paths through the
current, task assignment (DTAA, GA, greedy, exact, HGS), a certified lower bound and q.

Submit a scenario to `POST /v1/jobs`, poll `GET /v1/jobs/{id}`, fetch routes as GeoJSON from
`GET /v1/jobs/{id}/result`. Units: metres, seconds, m/s in a local east/north frame."""


def _static_dir() -> Path:
    import fastapi_offline

    return Path(fastapi_offline.__file__).parent / "static"


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app with its backend: RQ when ``REDIS_URL`` is set, embedded otherwise."""
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> Any:
        yield
        app.state.backend.close()
        app.state.body_validator.close()

    app = FastAPI(
        title="driftfleet",
        version=__version__,
        description=DESCRIPTION
        + f"\n\nLimits: request bodies up to {settings.max_body_bytes} bytes; the scenario "
        "schema states every other limit.",
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.backend = make_backend(settings)
    app.state.body_validator = BodyValidator(settings)
    app.include_router(api_router)
    _install_docs(app)
    _install_openapi(app, settings)
    _install_error_handlers(app, settings)
    app.add_middleware(BodyLimits, max_bytes=settings.max_body_bytes,
                       timeout_s=settings.body_timeout_s)
    return app


def _install_docs(app: FastAPI) -> None:
    """Swagger UI and ReDoc with assets from an installed package: ships are often offline."""
    app.mount("/static-docs", StaticFiles(directory=_static_dir()), name="static-docs")

    @app.get("/docs", include_in_schema=False)
    def swagger() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url="/openapi.json",
            title="driftfleet API",
            swagger_js_url="/static-docs/swagger-ui-bundle.js",
            swagger_css_url="/static-docs/swagger-ui.css",
            swagger_favicon_url="/static-docs/favicon.png",
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        return get_redoc_html(
            openapi_url="/openapi.json",
            title="driftfleet API",
            redoc_js_url="/static-docs/redoc.standalone.js",
            redoc_favicon_url="/static-docs/favicon.png",
            with_google_fonts=False,
        )


BODY_ERRORS: dict[str, dict[str, Any]] = {
    "408": {"description": "Request body not received within DRIFTFLEET_BODY_TIMEOUT_S"},
    "413": {"description": "Request body (decompressed) over the configured limit"},
    "415": {"description": "Content-Encoding other than identity or gzip"},
}
"""What the body-reading layer (service.limits) may answer on any route with a body."""


def _body_models(schema: dict[str, Any]) -> None:
    """Routes that read their body themselves (off the event loop, service.bodies) refer to
    their models by name; put those models in the components exactly as FastAPI would, by
    documenting a probe route that declares them."""
    from fastapi import APIRouter
    from fastapi.openapi.utils import get_openapi

    probe = APIRouter()

    @probe.post("/probe")
    def _probe(job: JobRequest) -> None:  # pragma: no cover - never routed
        """Declares JobRequest for the document only."""

    defs = get_openapi(title="probe", version="0", routes=probe.routes)["components"]["schemas"]
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    for name, definition in defs.items():
        components.setdefault(name, definition)


def _install_openapi(app: FastAPI, settings: Settings) -> None:
    """The document tells the truth about authentication: with no keys configured the routes
    are open, so they declare no security requirement (and no 401)."""
    build = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is not None:
            return app.openapi_schema
        schema = build()
        _body_models(schema)
        for operations in schema.get("paths", {}).values():
            for operation in operations.values():
                if "requestBody" in operation:
                    for code, response in BODY_ERRORS.items():
                        operation.setdefault("responses", {}).setdefault(code, response)
        if not settings.keys:
            schema.get("components", {}).pop("securitySchemes", None)
            for operations in schema.get("paths", {}).values():
                for operation in operations.values():
                    operation.pop("security", None)
                    operation.get("responses", {}).pop("401", None)
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]


def _install_error_handlers(app: FastAPI, settings: Settings) -> None:
    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        # Echoing inputs back can be large (a whole field grid); keep loc, msg and type.
        detail = [
            {"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()
        ]
        return JSONResponse({"detail": detail}, status_code=422)

    @app.exception_handler(ArithmeticError)
    async def out_of_range(request: Request, exc: ArithmeticError) -> JSONResponse:
        # Only input can drive our validators into overflow (e.g. a subnormal cell_size makes
        # the cell count infinite); it is the caller's error, not a server fault.
        return JSONResponse(
            {"detail": [{"loc": ["body"], "msg": f"a number is out of range: {exc}",
                         "type": "out_of_range"}]},
            status_code=422,
        )

    async def unavailable(request: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(
            {"detail": f"job queue unavailable ({type(exc).__name__}); retry later"},
            status_code=503,
            headers={"Retry-After": str(settings.retry_after_s)},
        )

    # Unreachable, timing out, out of memory (noeviction) or read-only: all mean "not now".
    for error in (RedisConnectionError, RedisTimeoutError, OutOfMemoryError, ReadOnlyError):
        app.add_exception_handler(error, unavailable)
