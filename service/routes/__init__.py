"""Routers per resource, aggregated in `api_router`."""

from driftfleet.service.routes import datasets, health, jobs, maps
from fastapi import APIRouter

api_router = APIRouter(prefix="/v1")
api_router.include_router(jobs.router)
api_router.include_router(maps.router)
api_router.include_router(datasets.router)
api_router.include_router(health.router)
