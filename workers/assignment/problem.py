"""The task-assignment problem of Bai et al. (2019), eqs. (2)-(4), as validated arrays.

Node numbering follows the paper: targets are nodes ``0..n-1`` and vehicle start positions
are nodes ``n..n+m-1``. Only columns for targets are stored because no route ever *enters* a
vehicle's start (routes are open: eq. (2) sums legs that end at targets).

Mission constraints extend the paper's model: a service time per target, an endurance per
vehicle (bound on its route's travel plus service time), a recovery point per vehicle (the
route's final leg, from its last target, is ``end_times``) and the objective, eq. (2) with
service (``total_time``) or the latest route finish (``makespan``). A vehicle without targets
stays where it is: its route is empty and lasts 0 s, with or without a recovery point. With
the defaults (no service, infinite endurance, zero end legs, ``total_time``) the problem is the
paper's and every solver takes its original path.

Scheduling extends it further (:mod:`workers.assignment.schedule`): a time window
``[earliest, latest]`` per target (a vehicle arriving early waits until ``earliest``; arriving
after ``latest`` is not allowed), a prize per target (a finite prize makes the target
optional: skipping it adds the prize to the objective; ``inf`` means required) and a release
time per vehicle (when it sets off). All times are seconds after the mission start. A route's
duration is then its finish less its departure (travel, waits, service, final leg); the
makespan is the latest finish after the mission start.

In time (``in_time``, :mod:`workers.assignment.leg_functions`) every leg's travel time depends
on when it sets off; ``times`` and ``end_times`` are then the functions' lower envelope
(:meth:`LegFunctions.lower`), which keeps every bound and every reachability check valid
unchanged, and every solver chains the legs at their actual departure times.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from driftfleet.workers.assignment.leg_functions import LegFunctions
from driftfleet.workers.assignment.schedule import ScheduleFlags
from driftfleet.workers.errors import AssignmentError

Objective = Literal["total_time", "makespan"]


def _frozen(array: np.ndarray) -> np.ndarray:
    # A private read-only copy keeps the frozen dataclass honest: callers cannot mutate the
    # matrices behind a solver's back, and solvers cannot corrupt the caller's arrays.
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Problem(ScheduleFlags):
    """One assignment instance: travel times, demands, capabilities and the radio network.

    Parameters
    ----------
    times : numpy.ndarray
        ``(P, n + m, n)`` float64 travel times in seconds, one slice per speed profile.
        ``times[p, i, j]`` is the time from node ``i`` (target ``i`` or vehicle ``i - n``'s
        start) to target ``j``. ``np.inf`` marks an unreachable pair; the diagonal of the
        target block must be 0.
    target_ids, vehicle_ids : tuple of str
        Identifiers of the ``n`` targets and ``m`` vehicles, unique.
    demands : tuple of tuple of str
        Per target, the capabilities it demands, each at most once (may be empty).
    capabilities : tuple of str
        Per vehicle, its one capability.
    profiles : numpy.ndarray
        ``(m,)`` ints: vehicle ``k`` travels with ``times[profiles[k]]``.
    vehicle_positions : numpy.ndarray
        ``(m, 2)`` metres, used only for DTAA's communication graph.
    communication_range : float or None
        Radio range in metres; ``None`` means every vehicle hears every other.
    service : numpy.ndarray, optional
        ``(n,)`` seconds each visit to a target takes (default 0).
    endurance : numpy.ndarray, optional
        ``(m,)`` seconds: the most travel plus service time a vehicle's route may take
        (default ``inf``).
    end_times : numpy.ndarray, optional
        ``(m, n)``: ``end_times[k, j]`` is the time from target ``j`` to vehicle ``k``'s
        recovery point with ``k``'s profile, 0 for an open route (default: all open).
    objective : {"total_time", "makespan"}
        What the solvers minimise: the sum of the route durations (eq. 2 plus service) or
        the latest route finish, plus the prizes of skipped targets.
    earliest, latest : numpy.ndarray, optional
        ``(n,)`` time window of each target, seconds after the mission start (default 0 and
        ``inf``: none); ``earliest <= latest``.
    prize : numpy.ndarray, optional
        ``(n,)`` seconds lost by skipping each target; ``inf`` (default) makes it required.
        Only a target with a single demand may have a finite prize.
    release : numpy.ndarray, optional
        ``(m,)`` seconds after the mission start at which each vehicle sets off (default 0).
    in_time : LegFunctions, optional
        Travel times as functions of the departure time (a time-varying current). The caller
        passes their lower envelope as ``times`` (``in_time.lower()``, checked) and may leave
        ``end_times`` out (it defaults to ``in_time.lower_end()``, checked when given). With
        more than one sampled departure the problem is :attr:`time_dependent`; with one it
        is the frozen problem those times describe.

    Raises
    ------
    AssignmentError
        On any inconsistent shape or value; ``path`` points at the culprit in the scenario.
    """

    times: np.ndarray
    target_ids: tuple[str, ...]
    vehicle_ids: tuple[str, ...]
    demands: tuple[tuple[str, ...], ...]
    capabilities: tuple[str, ...]
    profiles: np.ndarray
    vehicle_positions: np.ndarray
    communication_range: float | None = None
    # None means the default; __post_init__ always stores an array, hence the typing.
    service: np.ndarray = None  # type: ignore[assignment]
    endurance: np.ndarray = None  # type: ignore[assignment]
    end_times: np.ndarray = None  # type: ignore[assignment]
    objective: Objective = "total_time"
    earliest: np.ndarray = None  # type: ignore[assignment]
    latest: np.ndarray = None  # type: ignore[assignment]
    prize: np.ndarray = None  # type: ignore[assignment]
    release: np.ndarray = None  # type: ignore[assignment]
    in_time: LegFunctions | None = None

    def __post_init__(self) -> None:
        target_ids = tuple(str(t) for t in self.target_ids)
        vehicle_ids = tuple(str(v) for v in self.vehicle_ids)
        demands = tuple(tuple(str(c) for c in d) for d in self.demands)
        capabilities = tuple(str(c) for c in self.capabilities)
        n, m = len(target_ids), len(vehicle_ids)
        if m == 0:
            raise AssignmentError("at least one vehicle is required", ("vehicles",))
        _check_unique(target_ids, "targets")
        _check_unique(vehicle_ids, "vehicles")
        if len(demands) != n:
            raise AssignmentError(f"{len(demands)} demand lists for {n} targets", ("targets",))
        for i, demand in enumerate(demands):
            for j, cap in enumerate(demand):
                if cap in demand[:j]:
                    raise AssignmentError(
                        f"target {target_ids[i]} demands capability {cap!r} twice",
                        ("targets", i, "demands", j),
                    )
        if len(capabilities) != m:
            raise AssignmentError(
                f"{len(capabilities)} capabilities for {m} vehicles", ("vehicles",)
            )

        times = np.asarray(self.times, dtype=np.float64)
        if times.ndim == 2:
            times = times[None]
        if times.ndim != 3 or times.shape[1:] != (n + m, n) or times.shape[0] < 1:
            raise AssignmentError(
                f"times must have shape (P, {n + m}, {n}), got {np.shape(self.times)}",
                ("cost_matrix", "times"),
            )
        if np.isnan(times).any() or (times < 0).any():
            bad = np.argwhere(np.isnan(times) | (times < 0))[0]
            raise AssignmentError(
                f"travel time {times[tuple(bad)]} from node {bad[1]} to target {bad[2]} "
                f"(profile {bad[0]}) is not a non-negative number",
                ("cost_matrix", "times", int(bad[1]), int(bad[2])),
            )
        diag = times[:, np.arange(n), np.arange(n)]
        if (diag != 0).any():
            p, i = np.argwhere(diag != 0)[0]
            raise AssignmentError(
                f"time from target {target_ids[i]} to itself must be 0, got {diag[p, i]}",
                ("cost_matrix", "times", int(i), int(i)),
            )

        profiles = np.asarray(self.profiles)
        if profiles.shape != (m,) or not np.issubdtype(profiles.dtype, np.integer):
            raise AssignmentError(
                f"profiles must be {m} integers, got {self.profiles!r}", ("vehicles",)
            )
        bad_profile = np.flatnonzero((profiles < 0) | (profiles >= times.shape[0]))
        if bad_profile.size:
            k = int(bad_profile[0])
            raise AssignmentError(
                f"vehicle {vehicle_ids[k]} uses profile {profiles[k]} but times has "
                f"{times.shape[0]} profiles",
                ("vehicles", k, "speed"),
            )

        positions = np.asarray(self.vehicle_positions, dtype=np.float64)
        if positions.shape != (m, 2):
            raise AssignmentError(
                f"vehicle_positions must have shape ({m}, 2), got {positions.shape}",
                ("vehicles",),
            )
        if not np.isfinite(positions).all():
            k = int(np.argwhere(~np.isfinite(positions))[0, 0])
            raise AssignmentError(
                f"vehicle {vehicle_ids[k]} has a non-finite position",
                ("vehicles", k, "position"),
            )
        rng = self.communication_range
        if rng is not None:
            rng = float(rng)
            if not np.isfinite(rng) or rng <= 0:
                raise AssignmentError(
                    f"communication_range must be a positive number, got {rng}",
                    ("communication_range",),
                )

        if self.in_time is not None:
            self._check_in_time(times)
        service, endurance, end_times = self._mission_arrays(n, m, vehicle_ids)
        if self.objective not in OBJECTIVES:
            raise AssignmentError(
                f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}",
                ("objective",),
            )

        earliest, latest, prize, release = self._schedule_arrays(
            n, m, target_ids, vehicle_ids, demands
        )
        for name, value in (
            ("earliest", _frozen(earliest)),
            ("latest", _frozen(latest)),
            ("prize", _frozen(prize)),
            ("release", _frozen(release)),
            ("service", _frozen(service)),
            ("endurance", _frozen(endurance)),
            ("end_times", _frozen(end_times)),
            ("target_ids", target_ids),
            ("vehicle_ids", vehicle_ids),
            ("demands", demands),
            ("capabilities", capabilities),
            ("times", _frozen(times)),
            ("profiles", _frozen(profiles.astype(np.int64))),
            ("vehicle_positions", _frozen(positions)),
            ("communication_range", rng),
        ):
            object.__setattr__(self, name, value)

    def _check_in_time(self, times: np.ndarray) -> None:
        legs = self.in_time
        if not isinstance(legs, LegFunctions):
            raise AssignmentError(
                f"in_time must be LegFunctions, got {type(legs).__name__}", ("in_time",)
            )
        n, m = len(self.target_ids), len(self.vehicle_ids)
        want = (times.shape[0], n, m)
        if legs.shape != want:
            raise AssignmentError(
                f"in_time has (profiles, targets, vehicles) {legs.shape}, the problem {want}",
                ("in_time",),
            )
        # The lower envelope as the static times is what keeps the bounds certified.
        if not np.array_equal(times, legs.lower()):
            raise AssignmentError(
                "times must be in_time.lower(), the least sampled time of every leg",
                ("cost_matrix", "times"),
            )
        if self.end_times is None:
            object.__setattr__(self, "end_times", legs.lower_end())
        elif not np.array_equal(np.asarray(self.end_times, float), legs.lower_end()):
            raise AssignmentError(
                "end_times must be in_time.lower_end(), the least sampled time of every final leg",
                ("vehicles",),
            )

    @property
    def time_dependent(self) -> bool:
        """Whether legs take different times at different departures (``in_time`` with more
        than one sample): every solver then chains them at their actual departure times."""
        return self.in_time is not None and self.in_time.n_departures > 1

    def _mission_arrays(
        self, n: int, m: int, vehicle_ids: tuple[str, ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        service = np.zeros(n) if self.service is None else np.asarray(self.service, float)
        if service.shape != (n,) or not (np.isfinite(service) & (service >= 0)).all():
            raise AssignmentError(f"service must be {n} finite non-negative seconds", ("targets",))
        endurance = (
            np.full(m, np.inf) if self.endurance is None else np.asarray(self.endurance, float)
        )
        if endurance.shape != (m,) or np.isnan(endurance).any() or (endurance <= 0).any():
            bad = int(np.flatnonzero(~(endurance > 0))[0]) if endurance.shape == (m,) else 0
            raise AssignmentError(
                f"endurance must be {m} positive seconds (inf for none), vehicle "
                f"{vehicle_ids[bad]} has {endurance.ravel()[bad] if endurance.size else None}",
                ("vehicles", bad, "endurance"),
            )
        end_times = (
            np.zeros((m, n)) if self.end_times is None else np.asarray(self.end_times, float)
        )
        if end_times.shape != (m, n) or np.isnan(end_times).any() or (end_times < 0).any():
            raise AssignmentError(
                f"end_times must have shape ({m}, {n}) and hold non-negative seconds",
                ("vehicles",),
            )
        return service, endurance, end_times

    def _schedule_arrays(
        self,
        n: int,
        m: int,
        target_ids: tuple[str, ...],
        vehicle_ids: tuple[str, ...],
        demands: tuple[tuple[str, ...], ...],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        def array(value: np.ndarray | None, size: int, default: float, path: str) -> np.ndarray:
            out = np.full(size, default) if value is None else np.asarray(value, dtype=float)
            if out.shape != (size,) or np.isnan(out).any():
                raise AssignmentError(f"{path} must be {size} numbers", (path,))
            return out

        earliest = array(self.earliest, n, 0.0, "targets")
        latest = array(self.latest, n, np.inf, "targets")
        for i in np.flatnonzero(~np.isfinite(earliest) | (earliest > latest)):
            raise AssignmentError(
                f"target {target_ids[i]}'s time window [{earliest[i]:g}, {latest[i]:g}] is "
                "empty or unbounded below",
                ("targets", int(i), "time_window"),
            )
        prize = array(self.prize, n, np.inf, "targets")
        for i in np.flatnonzero(prize < 0):
            raise AssignmentError(
                f"target {target_ids[i]}'s prize must not be negative, got {prize[i]:g}",
                ("targets", int(i), "prize"),
            )
        for i in np.flatnonzero(np.isfinite(prize)):
            # Capabilities are solved apart; a shared optional target would tie them together.
            if len(demands[i]) != 1:
                raise AssignmentError(
                    f"target {target_ids[i]} has a prize but {len(demands[i])} demands; an "
                    "optional target must demand exactly one capability (split it into one "
                    "target per demand)",
                    ("targets", int(i), "prize"),
                )
        release = array(self.release, m, 0.0, "vehicles")
        for k in np.flatnonzero(~np.isfinite(release) | (release < 0)):
            raise AssignmentError(
                f"vehicle {vehicle_ids[k]} sets off at {release[k]:g} s, which is not a finite "
                "time at or after the mission start",
                ("vehicles", int(k), "available_from"),
            )
        return earliest, latest, prize, release

    @property
    def constrained(self) -> bool:
        """Whether any mission constraint or a non-default objective is set; if not, every
        solver runs exactly the paper's model."""
        return bool(
            self.objective != "total_time"
            or self.service.any()
            or np.isfinite(self.endurance).any()
            or self.end_times.any()
            or self.scheduled
        )

    def constraints_used(self) -> list[str]:
        """The mission constraints set, named as in the scenario with a first example, e.g.
        ``["endurance (vehicle V1)", "objective makespan"]``, for refusal messages."""
        used = []
        for name, values, ids, what in (
            ("endurance", np.isfinite(self.endurance), self.vehicle_ids, "vehicle"),
            ("end", self.end_times.any(axis=1), self.vehicle_ids, "vehicle"),
            ("service_time", self.service > 0, self.target_ids, "target"),
            (
                "time_window",
                (self.earliest > 0) | np.isfinite(self.latest),
                self.target_ids,
                "target",
            ),
            ("prize", np.isfinite(self.prize), self.target_ids, "target"),
            ("available_from", self.release > 0, self.vehicle_ids, "vehicle"),
        ):
            hits = np.flatnonzero(values)
            if hits.size:
                used.append(f"{name} ({what} {ids[int(hits[0])]})")
        if self.objective != "total_time":
            used.append(f"objective {self.objective}")
        return used

    @property
    def n_targets(self) -> int:
        """Number of targets ``n``."""
        return len(self.target_ids)

    @property
    def n_vehicles(self) -> int:
        """Number of vehicles ``m``."""
        return len(self.vehicle_ids)

    def vehicle_node(self, k: int) -> int:
        """Row of ``times`` holding vehicle ``k``'s start position."""
        return self.n_targets + k


OBJECTIVES = ("total_time", "makespan")


def _check_unique(ids: tuple[str, ...], what: str) -> None:
    seen: dict[str, int] = {}
    for i, ident in enumerate(ids):
        if ident in seen:
            raise AssignmentError(
                f"{what[:-1]} id {ident!r} is used twice (indices {seen[ident]} and {i})",
                (what, i, "id"),
            )
        seen[ident] = i
