"""The HTTP service: FastAPI app factory, settings, routes, queue backends."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("driftfleet")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
