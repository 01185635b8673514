"""What a NetCDF file may declare before any of its data is read.

A NetCDF-4 file is HDF5: its variables may be zlib-compressed, so a file of a few hundred kB
can declare 10000 x 10000 zeros (800 MB as float64) or a single chunk of gigabytes, and a
classic file can declare millions of time steps. `check_declared` looks only at the header
(dimension lengths, the number of variables, each variable's shape, its chunk shape and its
element size), through the netCDF4 library, and refuses a file past any of `DatasetLimits`
before xarray reads a single coordinate. It runs wherever a dataset is opened: on upload and
where a worker reads the dataset a job names.

Every call into netCDF4/HDF5 holds `HDF5_LOCK`: the HDF5 library (as built in the wheels) is
not thread-safe, and two threads inside it at once crash the process (SIGSEGV/SIGBUS).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

HDF5_LOCK = threading.RLock()
"""Held around every netCDF4/HDF5 call of this process (open, read, close)."""

TIME_NAMES = ("time", "t", "time_counter")
DEPTH_NAMES = ("depth", "lev", "level", "z", "deptht", "depthu")


@dataclass(frozen=True)
class DatasetLimits:
    """Bounds on what a NetCDF file may declare (settings ``DRIFTFLEET_DATASET_MAX_*``)."""

    max_nodes: int = 16_000_000
    """Grid nodes of one time/depth slice of any variable (two float64 slices: 256 MB)."""
    max_variables: int = 64
    """Variables in the file (coordinates included)."""
    max_dimension: int = 100_000
    """Length of any one dimension (a 1-D coordinate is read whole on open)."""
    max_time_steps: int = 10_000
    """Length of a time dimension (the metadata lists every instant)."""
    max_chunk_bytes: int = 64 * 1024 * 1024
    """Decompressed size of one HDF5 chunk: reading one value decompresses its whole chunk."""


_configured = DatasetLimits()


def configure(limits: DatasetLimits) -> None:
    """Set this process's limits (the API and ``driftfleet worker`` do, from their settings)."""
    global _configured
    _configured = limits


def configured() -> DatasetLimits:
    """The limits `configure` set (the defaults until then)."""
    return _configured


class DeclaredSizeError(Exception):
    """The header declares more than a limit; ``variable`` names the culprit if any."""

    def __init__(self, message: str, variable: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.variable = variable


def _is_outer(nc: Any, dim: str) -> bool:
    """Whether a dimension is a time or depth axis (one index of it is read per slice)."""
    var = nc.variables.get(dim)
    attrs = {k: str(var.getncattr(k)).lower() for k in var.ncattrs()} if var is not None else {}
    name = dim.lower()
    return (
        name in TIME_NAMES
        or name in DEPTH_NAMES
        or attrs.get("standard_name") in ("time", "depth")
        or attrs.get("axis", "").upper() in ("T", "Z")
        or "positive" in attrs
    )


def _is_time(nc: Any, dim: str) -> bool:
    var = nc.variables.get(dim)
    attrs = {k: str(var.getncattr(k)).lower() for k in var.ncattrs()} if var is not None else {}
    return (
        dim.lower() in TIME_NAMES
        or attrs.get("standard_name") == "time"
        or attrs.get("axis", "").upper() == "T"
    )


def check_declared(path: str, limits: DatasetLimits) -> None:
    """Refuse the NetCDF file at ``path`` if its header declares more than ``limits``.

    Raises
    ------
    DeclaredSizeError
        Which limit, and the variable at fault when one is.
    OSError, ValueError, ...
        Whatever netCDF4 raises on a file it cannot open (the caller reports it).
    """
    import netCDF4

    with HDF5_LOCK:
        nc = netCDF4.Dataset(path, "r")
        try:
            _check(nc, limits)
        finally:
            nc.close()


def _check(nc: Any, limits: DatasetLimits) -> None:
    if len(nc.variables) > limits.max_variables:
        raise DeclaredSizeError(
            f"the file declares {len(nc.variables)} variables, more than "
            f"{limits.max_variables} (DRIFTFLEET_DATASET_MAX_VARIABLES): keep the current's "
            "variables and coordinates only (e.g. ncks -v uo,vo)"
        )
    for name, dim in nc.dimensions.items():
        size = len(dim)
        if _is_time(nc, name) and size > limits.max_time_steps:
            raise DeclaredSizeError(
                f"time dimension {name!r} declares {size:,} steps, more than "
                f"{limits.max_time_steps:,} (DRIFTFLEET_DATASET_MAX_TIME_STEPS): subset the "
                "time range"
            )
        if size > limits.max_dimension:
            raise DeclaredSizeError(
                f"dimension {name!r} declares {size:,} values, more than "
                f"{limits.max_dimension:,} (DRIFTFLEET_DATASET_MAX_DIMENSION)"
            )
    for name, var in nc.variables.items():
        dims = var.dimensions
        sizes = [len(nc.dimensions[d]) for d in dims]
        nodes = math.prod(s for d, s in zip(dims, sizes, strict=True) if not _is_outer(nc, d))
        if nodes > limits.max_nodes:
            raise DeclaredSizeError(
                f"variable {name!r} declares {' x '.join(map(str, sizes))} values, a slice of "
                f"{nodes:,} nodes, more than {limits.max_nodes:,} "
                "(DRIFTFLEET_DATASET_MAX_NODES): crop it to the region (e.g. with "
                "copernicusmarine subset or ncks -d)",
                name,
            )
        chunks = var.chunking() if dims else "contiguous"
        if chunks != "contiguous" and chunks is not None:
            itemsize = getattr(var.dtype, "itemsize", 8) or 8
            size = math.prod(int(c) for c in chunks) * itemsize
            if size > limits.max_chunk_bytes:
                raise DeclaredSizeError(
                    f"variable {name!r} is stored in chunks of {list(chunks)} "
                    f"({size:,} bytes decompressed), more than {limits.max_chunk_bytes:,} "
                    "(DRIFTFLEET_DATASET_MAX_CHUNK_BYTES): rechunk it (e.g. nccopy -c)",
                    name,
                )
