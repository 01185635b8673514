"""The HTTP service: FastAPI app factory, settings, routes, queue backends."""
