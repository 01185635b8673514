"""The schedule of one route: arrivals, waits, service starts and the finish, under time
windows and a release time.

A vehicle sets off at its release time (seconds after the mission start) and chains its legs:
it arrives at a target after the leg's travel time, waits (holds station) until the target's
``earliest`` if it is early, serves for the target's service time and leaves. Arriving after
the target's ``latest`` makes the route infeasible. The route ends with the final leg to the
recovery point (0 for an open route). Waiting only when early is the best schedule of a fixed
order: every later event is a non-decreasing function of the previous one, so the earliest
finish at each target is also the earliest finish of the route.

With legs in time (:func:`chain_at`) a leg's arrival is a non-decreasing function of when it is
ready to leave (holding station for a better current included), so the same argument holds and
leaving as early as possible stays the best schedule of a fixed order.

The route's duration is its finish less its departure (travel, waits, service, final leg);
``total_time`` sums the durations and ``makespan`` is the latest finish after the mission start.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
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
    set_offs : tuple of float
        Per visited target, when the vehicle set off on the leg into it: when it was ready
        (the release, or the end of the previous service) unless it held station for a
        better current (legs in time).
    end_set_off : float
        When it set off on the final leg (the finish for an empty route).
    """

    departure: float
    arrivals: tuple[float, ...]
    waits: tuple[float, ...]
    starts: tuple[float, ...]
    finish: float
    late: int
    set_offs: tuple[float, ...] = ()
    end_set_off: float = float("nan")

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
    return chain_at(
        departure,
        len(legs),
        lambda i, now: now + float(legs[i]),
        service,
        earliest,
        latest,
        lambda now: now + float(end_leg),
    )


def chain_at(
    departure: float,
    size: int,
    arrive: Callable[[int, float], float],
    service: Sequence[float] | np.ndarray,
    earliest: Sequence[float] | np.ndarray,
    latest: Sequence[float] | np.ndarray,
    finish: Callable[[float], float],
    set_off: Callable[[int, float], float] | None = None,
    end_set_off: Callable[[float], float] | None = None,
) -> Schedule:
    """Schedule one route whose legs take a time that depends on when they set off (legs in
    time, :mod:`workers.assignment.leg_functions`); :func:`chain` is the case of fixed legs.

    Parameters
    ----------
    departure : float
        Release time of the vehicle.
    size : int
        Number of visited targets.
    arrive : callable
        ``arrive(i, t)``: arrival at the ``i``-th visited target of the leg ready to leave
        at ``t`` (holding station included); non-decreasing in ``t`` (FIFO), which makes
        leaving as early as possible the best schedule of the order.
    service, earliest, latest : sequence of float
        Of each visited target, in visiting order.
    finish : callable
        ``finish(t)``: arrival at the recovery point leaving the last target at ``t``.
    set_off, end_set_off : callable, optional
        When each leg actually sets off (after any hold) given when it is ready; default:
        when it is ready.

    Returns
    -------
    Schedule
    """
    now = float(departure)
    arrivals, waits, starts, set_offs = [], [], [], []
    late = -1
    for i in range(size):
        arrive_i = arrive(i, now)
        set_offs.append(now if set_off is None else set_off(i, now))
        begin = max(arrive_i, float(earliest[i]))
        if late < 0 and not within(arrive_i, float(latest[i])):
            late = i
        arrivals.append(arrive_i)
        waits.append(begin - arrive_i)
        starts.append(begin)
        now = begin + float(service[i])
    end = finish(now) if size else float(departure)
    last = now if end_set_off is None or not size else end_set_off(now)
    return Schedule(
        float(departure),
        tuple(arrivals),
        tuple(waits),
        tuple(starts),
        end,
        late,
        tuple(set_offs),
        last,
    )


def within(value: float, limit: float) -> bool:
    """``value <= limit`` up to a relative 1e-9, as solvers sum legs in their own order."""
    return value <= limit + 1e-9 * max(1.0, abs(limit))


class ScheduleFlags:
    """What a problem (or one capability's costs) asks beyond the paper: ``earliest``,
    ``latest`` and ``prize`` per target, ``release`` per vehicle, legs in time."""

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
    def time_dependent(self) -> bool:
        """Whether legs take different times at different departures (overridden by the
        classes that carry leg functions)."""
        return False

    @property
    def clocked(self) -> bool:
        """Whether a route's duration needs its schedule: waits at windows, or legs in time."""
        return self.timed or self.time_dependent

    @property
    def scheduled(self) -> bool:
        """Whether windows, prizes, release times or legs in time are set (the scheduling
        extension, which every solver's scheduling path handles)."""
        return self.timed or self.has_prizes or bool(self.release.any()) or self.time_dependent
