"""The mission: a validated scenario converted once into what every later stage works with.

`pipeline.convert.mission_of` builds it in one place from the wire model; path planning, the
assignment problem, the route legs, the result, the exports and the map layers read it and
never the scenario again. Every position is already in planning metres (a geographic
scenario's lon/lat projected into its local frame), so no stage can forget the projection.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from driftfleet.schemas.frames import Frame
    from driftfleet.workers.planning import PlanningSpec


ARRAYS = (
    "targets",
    "vehicles",
    "profiles",
    "service",
    "endurance",
    "ends",
    "end_index",
    "earliest",
    "latest",
    "prize",
    "release",
)
"""The array attributes, read-only once built."""


@dataclass(frozen=True, eq=False)
class Mission:
    """One scenario, converted: ids, demands, positions in planning metres, speeds, times.

    Attributes
    ----------
    target_ids, vehicle_ids : tuple of str
        In the scenario's order; index ``j`` (targets) and ``k`` (vehicles) everywhere below.
    demands : tuple of tuple of str
        The capabilities each target demands.
    capabilities : tuple of str
        Each vehicle's capability.
    targets, vehicles : ndarray, shape (n, 2) and (m, 2)
        Positions in planning metres.
    speeds : tuple of float
        The distinct vehicle speeds, sorted: one cost-matrix layer (profile) each; empty
        when the caller gave the travel times (one layer, every vehicle's profile 0).
    profiles : ndarray of int, shape (m,)
        Each vehicle's cost-matrix layer (its index into ``speeds``).
    service : ndarray, shape (n,)
        Each target's service time, s.
    endurance : ndarray, shape (m,)
        Each vehicle's endurance, s (inf: none).
    earliest, latest : ndarray, shape (n,)
        Each target's time window, s after the mission start (0 and inf when open).
    prize : ndarray, shape (n,)
        Each target's prize, s (inf: a required target).
    release : ndarray, shape (m,)
        When each vehicle sets off, s after the mission start.
    start_time : datetime or None
        The mission start (UTC), when the scenario gives one.
    ends : ndarray, shape (E, 2)
        The distinct recovery points, planning metres.
    end_index : ndarray of int, shape (m,)
        Each vehicle's recovery point in ``ends``; -1 for an open route.
    communication_range : float or None
        Range of the vehicles' network (DTAA), m; None: unlimited.
    spec : PlanningSpec or None
        The planner's view of the world; None when the caller gave the travel times.
    planning_inputs : dict or None
        Exactly what determines the planner's graph, as canonical wire dicts (the cache key).
    given_times : ndarray or None, shape (1, n + m, n)
        The caller's travel times (rows targets then vehicles, columns targets; inf: none).
    given_end_times : ndarray or None, shape (m, n)
        The caller's times from each target to each vehicle's recovery point (0: open route).
    frame : Frame or None
        The local metric projection of a geographic scenario; None for local metres.
    geographic_input : bool
        Whether the scenario's own coordinates are lon/lat (``"crs": "EPSG:4326"``).
    target_records, vehicle_records : tuple of dict
        The targets and vehicles as wire dicts in the scenario's frame, for the result's
        feature properties.
    """

    target_ids: tuple[str, ...]
    vehicle_ids: tuple[str, ...]
    demands: tuple[tuple[str, ...], ...]
    capabilities: tuple[str, ...]
    targets: np.ndarray
    vehicles: np.ndarray
    speeds: tuple[float, ...]
    profiles: np.ndarray
    service: np.ndarray
    endurance: np.ndarray
    earliest: np.ndarray
    latest: np.ndarray
    prize: np.ndarray
    release: np.ndarray
    start_time: datetime | None
    ends: np.ndarray
    end_index: np.ndarray
    communication_range: float | None
    spec: PlanningSpec | None
    planning_inputs: dict[str, Any] | None
    given_times: np.ndarray | None
    given_end_times: np.ndarray | None
    frame: Frame | None
    geographic_input: bool
    target_records: tuple[dict[str, Any], ...]
    vehicle_records: tuple[dict[str, Any], ...]

    def __post_init__(self) -> None:
        for name in ARRAYS:
            getattr(self, name).setflags(write=False)

    @property
    def n(self) -> int:
        """Number of targets."""
        return len(self.target_ids)

    @property
    def m(self) -> int:
        """Number of vehicles."""
        return len(self.vehicle_ids)

    @property
    def planned(self) -> bool:
        """Whether travel times come from path planning (not from the caller)."""
        return self.spec is not None

    @property
    def time_dependent(self) -> bool:
        """Whether the current changes in time: the spec's field is a `TimeVaryingField` (a
        field with two or more times, or a dataset read in time over two or more steps).
        False for a current that does not change and for caller-given travel times."""
        return self.field_times is not None

    @property
    def field_times(self) -> tuple[float, ...] | None:
        """The times of a current that changes in time, seconds after the mission start (the
        current is held at the last after it); None otherwise."""
        from driftfleet.workers.planning import TimeVaryingField

        field = self.spec.field if self.spec is not None else None
        return field.times if isinstance(field, TimeVaryingField) else None

    @property
    def field_from_dataset(self) -> bool:
        """Whether the current is a dataset's (its times are the file's time steps)."""
        field = (self.planning_inputs or {}).get("field") or {}
        return bool(field.get("kind") == "dataset")

    def end_of(self, k: int) -> np.ndarray | None:
        """Vehicle ``k``'s recovery point in planning metres, or None (an open route)."""
        e = int(self.end_index[k])
        return None if e < 0 else self.ends[e]
