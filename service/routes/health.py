from __future__ import annotations

from driftfleet.schemas.jobs import Health
from fastapi import APIRouter, Request, Response

router = APIRouter(tags=["health"])


@router.get(
    "/health",
    operation_id="get_health",
    response_model=Health,
    responses={503: {"model": Health, "description": "Redis unreachable"}},
    summary="Liveness, queue kind and Redis reachability (no API key needed)",
)
def health(request: Request, response: Response) -> Health:
    from driftfleet import __version__

    backend = request.app.state.backend
    redis = backend.redis_status()
    if redis == "unreachable":
        response.status_code = 503
        response.headers["Retry-After"] = str(request.app.state.settings.retry_after_s)
    return Health(
        status="degraded" if redis == "unreachable" else "ok",
        queue=backend.kind,
        redis=redis,
        version=__version__,
    )
