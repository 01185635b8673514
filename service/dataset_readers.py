"""Uploaded NetCDF files read in worker processes, each within a time budget.

Reading a NetCDF file runs the HDF5 (or classic NetCDF) C library on bytes anybody can send:
a corrupted file can crash it, a fuzzed header can keep it busy for seconds, and HDF5 must
never run on two threads of one process at once. So the API never reads an upload itself:
each of ``DRIFTFLEET_DATASET_PROCESSES`` processes reads one file at a time (no two HDF5 calls
in one process), an upload that takes longer than ``DRIFTFLEET_DATASET_READ_TIMEOUT_S`` has
its process killed and answers 422, a process that dies (a crash in the library) answers 422
and is replaced, and the API process is never touched. Uploads run side by side, up to one
per process: a slow one delays no other. At most ``DRIFTFLEET_DATASET_QUEUE`` more wait for a
process; one more is 503 with Retry-After.
"""

from __future__ import annotations

import asyncio
import contextlib
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from driftfleet.service.errors import ServiceError
from driftfleet.workers.geo import currents
from driftfleet.workers.geo.netcdf_limits import DatasetLimits

READER_NICENESS = 5
"""Reading files is bulk work: on a busy machine the API's event loop gets the CPU first."""


def _start_reader() -> None:
    """In a fresh reader process: die with the API, yield the CPU, import the readers."""
    import ctypes
    import os
    import signal

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    with contextlib.suppress(OSError):
        os.nice(READER_NICENESS)
    import netCDF4  # noqa: F401
    import xarray  # noqa: F401


def _ready() -> bool:
    return True


def read_info(data: bytes, dataset_id: str, limits: DatasetLimits) -> tuple[str, Any]:
    """``("ok", metadata)`` or ``("invalid", (code, message))``: plain values for the pipe."""
    import ctypes
    import gc

    try:
        return "ok", currents.info(data, dataset_id, limits)
    except currents.DatasetError as exc:
        return "invalid", (exc.code, exc.message)
    finally:
        # Hand what the read took back to the system: an idle reader stays small.
        gc.collect()
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6").malloc_trim(0)


class DatasetReaders:
    """A set of one-process executors: an upload takes a free one, or waits for one."""

    def __init__(
        self,
        processes: int,
        queue: int,
        timeout_s: float,
        limits: DatasetLimits,
        retry_after_s: int,
    ) -> None:
        self.processes = processes
        self.capacity = processes + queue
        self.timeout_s = timeout_s
        self.limits = limits
        self.retry_after_s = retry_after_s
        self.pending = 0
        self.idle: list[ProcessPoolExecutor] = []
        self.started = 0
        self._free: asyncio.Semaphore | None = None

    async def _executor(self) -> ProcessPoolExecutor:
        if self.idle:
            return self.idle.pop()
        self.started += 1
        # spawn, not fork: the API's process has threads (and Redis sockets) not to copy.
        executor = ProcessPoolExecutor(
            1, mp_context=multiprocessing.get_context("spawn"), initializer=_start_reader
        )
        # Started (imports done) before the file's time budget begins: a busy machine's slow
        # start-up is not the file's fault.
        await asyncio.wrap_future(executor.submit(_ready))
        return executor

    async def info(self, data: bytes, dataset_id: str) -> dict[str, Any]:
        """The upload's metadata; raises the matching ServiceError (422, 503)."""
        if self.pending >= self.capacity:
            raise ServiceError(
                503,
                "dataset_readers_busy",
                "too many uploads are being read; retry later",
                headers={"Retry-After": str(self.retry_after_s)},
            )
        if self._free is None:
            self._free = asyncio.Semaphore(self.processes)
        self.pending += 1
        try:
            async with self._free:
                executor = await self._executor()
                keep = True
                try:
                    future = executor.submit(read_info, data, dataset_id, self.limits)
                    kind, detail = await asyncio.wait_for(
                        asyncio.wrap_future(future), self.timeout_s
                    )
                except TimeoutError:
                    keep = False
                    raise _invalid(
                        "dataset_read_timeout",
                        f"reading the file took longer than {self.timeout_s:g} s "
                        "(DRIFTFLEET_DATASET_READ_TIMEOUT_S)",
                    ) from None
                except BrokenProcessPool:
                    keep = False
                    raise _invalid(
                        "invalid_dataset",
                        "not a readable NetCDF file: the NetCDF/HDF5 library failed on it",
                    ) from None
                finally:
                    if keep:
                        self.idle.append(executor)
                    else:
                        _kill(executor)
        finally:
            self.pending -= 1
        if kind == "ok":
            return dict(detail)
        raise _invalid(*detail)

    def close(self) -> None:
        for executor in self.idle:
            executor.shutdown(wait=True, cancel_futures=True)
        self.idle = []


def _invalid(code: str, message: str) -> ServiceError:
    return ServiceError(
        422, code, message, ["body"], detail=[{"loc": ["body"], "msg": message, "type": code}]
    )


def _kill(executor: ProcessPoolExecutor) -> None:
    """End a reader now (a timed-out one is still inside the C library: no shutdown)."""
    for process in list(getattr(executor, "_processes", {}).values()):
        with contextlib.suppress(Exception):
            process.kill()
    executor.shutdown(wait=False, cancel_futures=True)
