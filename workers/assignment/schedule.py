"""The schedule of one route: arrivals, waits, service starts and the finish, under time
windows and a release time.

A vehicle sets off at its release time (seconds after the mission start) and chains its legs:
it arrives at a target after the leg's travel time, waits (holds station) until the target's
``earliest`` if it is early, serves for the target's service time and leaves. Arriving after
the target's ``latest`` makes the route infeasible. The route ends with the final leg to the
recovery point (0 for an open route). Waiting only when early is the best schedule of a fixed
order: every later event is a non-decreasing function of the previous one, so the earliest
finish at each target is also the earliest finish of the route.

The route's duration is its finish less its departure (travel, waits, service, final leg);
``total_time`` sums the durations and ``makespan`` is the latest finish after the mission start.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Schedule:
    """The timed visit of one route.

    Attributes
    ----------
    departure : float
        Seconds after the mission start at which the vehicle sets off.
    arrivals, waits, starts : tuple of float
        Per visited target: arrival, time held before serving, service start (seconds after
        the mission start for arrivals and starts).
    finish : float
        Arrival at the recovery point (or the end of the last service for an open route);
        the departure for an empty route.
    late : int
        Position in the route of the first target reached after its ``latest``, or -1.
    """

    departure: float
    arrivals: tuple[float, ...]
    waits: tuple[float, ...]
    starts: tuple[float, ...]
    finish: float
    late: int

    @property
    def duration(self) -> float:
        """Finish less departure: travel, waits, service and the final leg."""
        return self.finish - self.departure

    @property
    def feasible(self) -> bool:
        """Whether every window along the route is met."""
        return self.late < 0


def chain(
    departure: float,
    legs: Sequence[float] | np.ndarray,
    service: Sequence[float] | np.ndarray,
    earliest: Sequence[float] | np.ndarray,
    latest: Sequence[float] | np.ndarray,
    end_leg: float,
) -> Schedule:
    """Schedule the legs of one route (module docstring).

    Parameters
    ----------
    departure : float
        Release time of the vehicle.
    legs : sequence of float
        Travel time of the leg *into* each visited target, in visiting order.
    service, earliest, latest : sequence of float
        Of each visited target, in visiting order.
    end_leg : float
        Travel time from the last target to the recovery point (0: open route).

    Returns
    -------
    Schedule
    """
    now = float(departure)
    arrivals, waits, starts = [], [], []
    late = -1
    for i, leg in enumerate(legs):
        arrive = now + float(leg)
        begin = max(arrive, float(earliest[i]))
        if late < 0 and not within(arrive, float(latest[i])):
            late = i
        arrivals.append(arrive)
        waits.append(begin - arrive)
        starts.append(begin)
        now = begin + float(service[i])
    finish = now + float(end_leg) if len(arrivals) else float(departure)
    return Schedule(float(departure), tuple(arrivals), tuple(waits), tuple(starts), finish, late)


def within(value: float, limit: float) -> bool:
    """``value <= limit`` up to a relative 1e-9, as solvers sum legs in their own order."""
    return value <= limit + 1e-9 * max(1.0, abs(limit))


class ScheduleFlags:
    """What a problem (or one capability's costs) asks beyond the paper: ``earliest``,
    ``latest`` and ``prize`` per target, ``release`` per vehicle."""

    earliest: np.ndarray
    latest: np.ndarray
    prize: np.ndarray
    release: np.ndarray

    @property
    def timed(self) -> bool:
        """Whether some target has a time window: route durations may then include waits."""
        return bool((self.earliest > 0).any() or np.isfinite(self.latest).any())

    @property
    def has_prizes(self) -> bool:
        """Whether some target is optional (a finite prize)."""
        return bool(np.isfinite(self.prize).any())

    @property
    def scheduled(self) -> bool:
        """Whether windows, prizes or release times are set (the scheduling extension)."""
        return self.timed or self.has_prizes or bool(self.release.any())
