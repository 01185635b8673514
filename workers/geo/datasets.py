"""Where uploaded current datasets live: Redis (so workers on every machine read them) or this
process's memory (embedded executor, CLI).

A dataset's id is the SHA-256 of its bytes, so identical uploads share one copy and a job can
name a dataset by id wherever it runs. The API keeps, beside the bytes, the metadata object it
answers and the digests of the keys that uploaded it (a dataset is visible to those keys only,
as jobs are). Decoded slices are kept in a small per-process LRU: a job and its fan-out chunks
resample the same slice several times.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol

from driftfleet.workers.errors import PlanningError
from driftfleet.workers.geo import currents

KEY_PREFIX = "driftfleet:dataset:"
DEFAULT_TTL_S = 30 * 24 * 3600
SLICE_CACHE_ENTRIES = 4
PUBLIC = ""
"""Owner recorded when the API runs without keys."""


def dataset_id(data: bytes) -> str:
    """The content address of a dataset: SHA-256 of its bytes, hex."""
    return hashlib.sha256(data).hexdigest()


class DatasetStore(Protocol):
    def put(
        self, dataset_id: str, data: bytes, meta: dict[str, Any], owner: str | None
    ) -> None: ...

    def meta(self, dataset_id: str, owner: str | None) -> dict[str, Any] | None: ...

    def data(self, dataset_id: str) -> bytes | None: ...


class MemoryDatasets:
    """Datasets in this process (no expiry: the embedded executor's uploads and the CLI's)."""

    def __init__(self) -> None:
        self._items: dict[str, tuple[bytes, dict[str, Any], set[str]]] = {}
        self._lock = threading.Lock()

    def put(self, dataset_id: str, data: bytes, meta: dict[str, Any], owner: str | None) -> None:
        with self._lock:
            _, _, owners = self._items.get(dataset_id, (data, meta, set()))
            self._items[dataset_id] = (data, meta, owners | {owner or PUBLIC})

    def meta(self, dataset_id: str, owner: str | None) -> dict[str, Any] | None:
        with self._lock:
            item = self._items.get(dataset_id)
        return item[1] if item is not None and (owner or PUBLIC) in item[2] else None

    def data(self, dataset_id: str) -> bytes | None:
        with self._lock:
            item = self._items.get(dataset_id)
        return item[0] if item is not None else None


class RedisDatasets:
    """``driftfleet:dataset:<id>`` (bytes), ``...:meta`` (JSON) and ``...:owners`` (a set),
    with a TTL refreshed by every upload."""

    def __init__(self, connection: Any, ttl_s: int = DEFAULT_TTL_S) -> None:
        self.connection = connection
        self.ttl_s = ttl_s

    def put(self, dataset_id: str, data: bytes, meta: dict[str, Any], owner: str | None) -> None:
        key = KEY_PREFIX + dataset_id
        with self.connection.pipeline(transaction=True) as pipe:
            pipe.set(key, data, ex=self.ttl_s)
            pipe.set(key + ":meta", json.dumps(meta), ex=self.ttl_s)
            pipe.sadd(key + ":owners", owner or PUBLIC)
            pipe.expire(key + ":owners", self.ttl_s)
            pipe.execute()

    def meta(self, dataset_id: str, owner: str | None) -> dict[str, Any] | None:
        key = KEY_PREFIX + dataset_id
        with self.connection.pipeline(transaction=False) as pipe:
            pipe.get(key + ":meta")
            pipe.sismember(key + ":owners", owner or PUBLIC)
            raw, visible = pipe.execute()
        return json.loads(raw) if raw is not None and visible else None

    def data(self, dataset_id: str) -> bytes | None:
        value = self.connection.get(KEY_PREFIX + dataset_id)
        return bytes(value) if value is not None else None


def with_currents(
    scenario: dict[str, Any], data: bytes, time: str | None = None, depth: float | None = None
) -> tuple[dict[str, Any], MemoryDatasets]:
    """``scenario`` (a wire dict) with its field replaced by the NetCDF ``data`` (keeping a
    dataset field's other choices), and a memory store holding it: what the CLI's
    ``--currents`` and ``driftfleet.solve(currents=...)`` do.

    Raises
    ------
    DatasetError
        ``data`` is not NetCDF or holds no usable current.
    """
    store = MemoryDatasets()
    found = dataset_id(data)
    store.put(found, data, currents.info(data, found), None)
    old = scenario.get("field") or {}
    field = {
        k: old[k]
        for k in ("u", "v", "time", "depth", "land")
        if old.get("kind") == "dataset" and k in old
    }
    field.update(kind="dataset", id=found)
    if time is not None:
        field["time"] = time
    if depth is not None:
        field["depth"] = depth
    return {**scenario, "field": field}, store


_SLICES: OrderedDict[tuple[Any, ...], currents.CurrentSlice | currents.CurrentSeries] = (
    OrderedDict()
)
_SLICES_LOCK = threading.Lock()


def current_slice(
    store: DatasetStore | None,
    dataset_id: str,
    u: str | None,
    v: str | None,
    time: str | None,
    depth: float | None,
) -> currents.CurrentSlice:
    """The selected slice of a stored dataset (decoded once per process and selection).

    Raises
    ------
    PlanningError
        No such dataset (path ``("field", "id")``).
    DatasetError
        The dataset holds no usable current for this selection.
    """
    found = _cached(
        (dataset_id, u, v, time, depth),
        store,
        dataset_id,
        lambda data: currents.read(data, u, v, time, depth),
    )
    assert isinstance(found, currents.CurrentSlice)
    return found


def current_series(
    store: DatasetStore | None,
    dataset_id: str,
    u: str | None,
    v: str | None,
    start: str,
    depth: float | None,
) -> currents.CurrentSeries:
    """A stored dataset read in time from the instant ``start`` on (decoded once per process
    and selection; the slices together hold no more nodes than one slice may).

    Raises
    ------
    PlanningError, DatasetError
        As `current_slice`; also too many time steps (path ``("field", "time")``) or a
        ``start`` outside the file's times (``("start_time",)``).
    """
    found = _cached(
        (dataset_id, u, v, ("from", start), depth),
        store,
        dataset_id,
        lambda data: currents.read_series(data, u, v, start, depth),
    )
    assert isinstance(found, currents.CurrentSeries)
    return found


def _cached(
    key: tuple[Any, ...],
    store: DatasetStore | None,
    dataset_id: str,
    decode: Callable[[bytes], currents.CurrentSlice | currents.CurrentSeries],
) -> currents.CurrentSlice | currents.CurrentSeries:
    with _SLICES_LOCK:
        hit = _SLICES.get(key)
        if hit is not None:
            _SLICES.move_to_end(key)
            return hit
    data = store.data(dataset_id) if store is not None else None
    if data is None:
        raise PlanningError(
            f"no dataset {dataset_id!r}: upload the NetCDF file with POST /v1/datasets "
            "(datasets expire after their TTL)",
            ("field", "id"),
        )
    # The process's bounds on what the file declares (netcdf_limits.configure), checked before
    # any data is read: a dataset stored by another version, or a variable the upload never
    # read (``u`` named by the job), cannot balloon the worker either.
    found = decode(data)
    with _SLICES_LOCK:
        _SLICES[key] = found
        while len(_SLICES) > SLICE_CACHE_ENTRIES:
            _SLICES.popitem(last=False)
    return found
