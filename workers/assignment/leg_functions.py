"""Travel times that depend on when a leg sets off: the assignment's view of a time-varying
current.

The planner samples every leg at a few departure times ``d_0 < ... < d_{J-1}`` (seconds after
the mission start). Between samples a leg's travel time ``tau(t)`` is linear in ``t``, held
before the first sample and after the last. A vehicle may hold station where it is (at a
target or at its start) before setting off, so the arrival of a leg ready to leave at ``t`` is

``A(t) = min(t + tau(t), min over d_k > t of (d_k + tau_k))``

and its duration ``A(t) - t``. Because ``t + tau(t)`` is linear between samples and increasing
after the last, ``A(t) = min over s >= t of (s + tau(s))``: ``A`` is non-decreasing (FIFO, the
first-in-first-out property), so leaving as early as possible is optimal for a fixed order,
and dynamic programmes on earliest arrival times stay exact. The minimum over later samples
is precomputed as a suffix minimum of ``d_k + tau_k``, so one evaluation is a binary search
and a few reads.

An unreachable sample (``inf``) makes the leg unreachable on the open intervals next to it;
holding until a later reachable sample is still allowed. ``lower()`` (the minimum over the
samples) bounds every leg's duration at every departure from below, since ``A(t) - t >=
min_k tau_k``: it is the static surrogate the bounds and the reachability checks use.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np
from driftfleet.workers.errors import AssignmentError


def _read_only(array: np.ndarray) -> np.ndarray:
    out = np.ascontiguousarray(array, dtype=np.float64).copy()
    out.setflags(write=False)
    return out


def _suffix_arrivals(departures: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """``(J + 1, ...)``: row ``k`` is ``min over k' >= k of (d_k' + tau_k')``, row ``J`` inf;
    ``departures`` is ``(J,)`` or already shaped to broadcast against ``samples``."""
    shape = (-1,) + (1,) * (samples.ndim - 1)
    d = departures.reshape(shape) if departures.ndim == 1 else departures
    arrive = d + samples
    out = np.full((samples.shape[0] + 1, *samples.shape[1:]), np.inf)
    out[:-1] = np.minimum.accumulate(arrive[::-1], axis=0)[::-1]
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class LegFunctions:
    """Travel times of every leg sampled at departure times (module docstring).

    Parameters
    ----------
    departures : numpy.ndarray
        ``(J,)`` strictly increasing seconds after the mission start, ``J >= 1``; or
        ``(n + m, J)``, each source node its own increasing times (a final leg from target
        ``j`` uses row ``j``): the planner samples each source where its legs set off.
    times : numpy.ndarray
        ``(J, P, n + m, n)``: travel time of leg ``i -> j`` with speed profile ``p`` setting
        off at ``departures[k]`` (node numbering of :class:`workers.assignment.Problem`:
        targets, then vehicle starts); ``inf`` marks an unreachable leg, the diagonal of the
        target block is 0.
    end_times : numpy.ndarray
        ``(J, m, n)``: from target ``j`` to vehicle ``k``'s recovery point (``k``'s profile)
        setting off at ``departures[k]``; 0 for an open route.

    Raises
    ------
    AssignmentError
        On an inconsistent shape or value, path ``("in_time", name, ...)``.
    """

    departures: np.ndarray
    times: np.ndarray
    end_times: np.ndarray
    # Derived in __post_init__: the suffix minima of d_k + tau_k, the departures as
    # floats and the gaps between them (inf after the last).
    _later: np.ndarray = field(init=False, repr=False, compare=False)
    _end_later: np.ndarray = field(init=False, repr=False, compare=False)
    _d: list[float] = field(init=False, repr=False, compare=False)
    _gap: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        d = np.asarray(self.departures, dtype=np.float64)
        if d.ndim not in (1, 2) or d.size < 1 or not np.isfinite(d).all():
            raise AssignmentError(
                f"departures must be at least one finite number of seconds, got shape "
                f"{np.shape(self.departures)}",
                ("in_time", "departures"),
            )
        steps = np.argwhere(np.diff(d, axis=-1) <= 0)
        if steps.size:
            at = tuple(int(x) for x in steps[0])
            at = (*at[:-1], at[-1] + 1)
            raise AssignmentError(
                f"departures must be strictly increasing: {d[(*at[:-1], at[-1] - 1)]:g} s "
                f"then {d[at]:g} s",
                ("in_time", "departures", *at),
            )
        times = np.asarray(self.times, dtype=np.float64)
        j_count = d.shape[-1]
        if times.ndim != 4 or times.shape[0] != j_count or times.shape[2] < times.shape[3]:
            raise AssignmentError(
                f"times must have shape ({j_count}, P, n + m, n), got {np.shape(self.times)}",
                ("in_time", "times"),
            )
        _, _, rows, n = times.shape
        m = rows - n
        if d.ndim == 2 and d.shape[0] != rows:
            raise AssignmentError(
                f"departures per source must have shape ({rows}, {j_count}), got {d.shape}",
                ("in_time", "departures"),
            )
        bad = np.isnan(times) | (times < 0)
        if bad.any():
            at = tuple(int(x) for x in np.argwhere(bad)[0])
            raise AssignmentError(
                f"travel time {times[at]} of leg {at[2]} -> {at[3]} (profile {at[1]}, "
                f"departure {at[0]}) is not a non-negative number",
                ("in_time", "times", *at),
            )
        diag = times[:, :, np.arange(n), np.arange(n)]
        if (diag != 0).any():
            k, p, i = (int(x) for x in np.argwhere(diag != 0)[0])
            raise AssignmentError(
                f"time from target {i} to itself must be 0, got {diag[k, p, i]} (profile {p}, "
                f"departure {k})",
                ("in_time", "times", k, p, i, i),
            )
        end = np.asarray(self.end_times, dtype=np.float64)
        if end.shape != (j_count, m, n):
            raise AssignmentError(
                f"end_times must have shape ({j_count}, {m}, {n}), got {np.shape(self.end_times)}",
                ("in_time", "end_times"),
            )
        bad = np.isnan(end) | (end < 0)
        if bad.any():
            at = tuple(int(x) for x in np.argwhere(bad)[0])
            raise AssignmentError(
                f"end time {end[at]} of vehicle {at[1]} from target {at[2]} is not a "
                "non-negative number",
                ("in_time", "end_times", *at),
            )
        d_ro, times_ro, end_ro = _read_only(d), _read_only(times), _read_only(end)
        if d.ndim == 1:
            later = _suffix_arrivals(d_ro, times_ro)
            end_later = _suffix_arrivals(d_ro, end_ro)
            listed: list[float] | list[list[float]] = [float(x) for x in d_ro]
            gap = np.append(np.diff(d_ro), np.inf)
        else:
            # Per source row: d[i, k] is the k-th departure sampled from node i; a final leg
            # from target j sets off from j, so it uses row j.
            later = _suffix_arrivals(d_ro.T[:, None, :, None], times_ro)
            end_later = _suffix_arrivals(d_ro[:n].T[:, None, :], end_ro)
            listed = [[float(x) for x in row] for row in d_ro]
            gap = np.concatenate([np.diff(d_ro, axis=1), np.full((rows, 1), np.inf)], axis=1)
        for name, value in (
            ("departures", d_ro),
            ("times", times_ro),
            ("end_times", end_ro),
            ("_later", later),
            ("_end_later", end_later),
            ("_d", listed),
            ("_gap", gap),
        ):
            object.__setattr__(self, name, value)

    @property
    def n_departures(self) -> int:
        """Number of sampled departures ``J`` (per source, when each has its own)."""
        return int(self.departures.shape[-1])

    @property
    def per_source(self) -> bool:
        """Whether each source node has its own departure times (``departures`` (n + m, J))."""
        return self.departures.ndim == 2

    def sources(self, rows: np.ndarray) -> np.ndarray:
        """The departures of a sub-problem whose node ``r`` is node ``rows[r]`` here: as they
        are when shared, else those rows."""
        if not self.per_source:
            return self.departures
        return self.departures[np.asarray(rows, dtype=np.int64)]

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(P, n, m)``: profiles, targets and vehicles."""
        _, p, rows, n = self.times.shape
        return p, n, rows - n

    def lower(self) -> np.ndarray:
        """``(P, n + m, n)``: every leg's least sampled time, a lower bound of its duration at
        any departure; the ``times`` a :class:`workers.assignment.Problem` in time carries."""
        return self.times.min(axis=0)

    def lower_end(self) -> np.ndarray:
        """``(m, n)``: the least sampled time of every final leg (``Problem.end_times``)."""
        return self.end_times.min(axis=0)

    # Evaluation. The scalar path (a bisection and three reads) is what route chains call
    # leg by leg; the array path evaluates many legs at many departures at once, for the
    # dynamic programmes and the insertion bids. Both compute the same floats in the same
    # order, so a route chained either way has the same schedule.

    def arrival(
        self, p: int | np.ndarray, i: int | np.ndarray, j: int | np.ndarray, t: float | np.ndarray
    ) -> np.ndarray:
        """Arrival ``A(t)`` at target ``j`` of the leg from node ``i`` with profile ``p``
        ready to set off at ``t`` (module docstring); arguments broadcast."""
        if self.per_source:
            return _arrival_rows(
                self.departures, self._gap, self.times, self._later, (p, i, j), i, t
            )
        return _arrival(self.departures, self._gap, self.times, self._later, (p, i, j), t)

    def end_arrival(
        self, k: int | np.ndarray, j: int | np.ndarray, t: float | np.ndarray
    ) -> np.ndarray:
        """Arrival of vehicle ``k`` at its recovery point from target ``j`` ready at ``t``."""
        if self.per_source:
            return _arrival_rows(
                self.departures, self._gap, self.end_times, self._end_later, (k, j), j, t
            )
        return _arrival(self.departures, self._gap, self.end_times, self._end_later, (k, j), t)

    def arrive(self, p: int, i: int, j: int, t: float) -> float:
        """:meth:`arrival` for one leg at one time, as a float (the fast scalar path)."""
        return _arrive(self._row(i), self.times, self._later, (p, i, j), t)

    def arrive_end(self, k: int, j: int, t: float) -> float:
        """:meth:`end_arrival` for one final leg at one time, as a float."""
        return _arrive(self._row(j), self.end_times, self._end_later, (k, j), t)

    def leg(self, p: int, i: int, j: int, t: float) -> float:
        """Duration ``A(t) - t`` of leg ``i -> j`` with profile ``p`` ready at ``t`` (holding
        station included)."""
        return self.arrive(p, i, j, t) - float(t)

    def end_leg(self, k: int, j: int, t: float) -> float:
        """Duration of vehicle ``k``'s final leg from target ``j`` ready at ``t``."""
        return self.arrive_end(k, j, t) - float(t)

    def set_off(self, p: int, i: int, j: int, t: float) -> float:
        """When the vehicle actually leaves on leg ``i -> j`` ready at ``t``: ``t`` itself, or
        the later sample it holds station for (the one that attains ``A(t)``)."""
        return _set_off(self._row(i), self.times, self._later, (p, i, j), t)

    def end_set_off(self, k: int, j: int, t: float) -> float:
        """:meth:`set_off` for vehicle ``k``'s final leg from target ``j``."""
        return _set_off(self._row(j), self.end_times, self._end_later, (k, j), t)

    def _row(self, i: int) -> list[float]:
        return self._d[int(i)] if self.per_source else self._d  # type: ignore[return-value]


def _arrival(
    d: np.ndarray,
    gap: np.ndarray,
    samples: np.ndarray,
    later: np.ndarray,
    index: tuple[int | np.ndarray, ...],
    t: float | np.ndarray,
) -> np.ndarray:
    # A(t) for arrays: tau by interpolation between the samples around t, held outside (the
    # weight is 0 before the first sample, where (t - d_0) < 0, and after the last, whose gap
    # is inf), then the least of leaving now and holding for a later sample.
    t = np.asarray(t, dtype=np.float64)
    k = np.searchsorted(d, t, side="right") - 1
    lo = np.maximum(k, 0)
    a = samples[(lo, *index)]
    if d.size == 1:
        tau = a
    else:
        b = samples[(np.minimum(lo + 1, d.size - 1), *index)]
        with np.errstate(invalid="ignore"):
            w = np.fmax((t - d[lo]) / gap[lo], 0.0)  # fmax: t = inf gives inf / inf, 0
            tau = a + w * (b - a)
        bad = np.isnan(tau)
        if bad.any():
            # Next to an unreachable sample the leg is unreachable, except exactly at one.
            tau = np.where(bad, np.where(w == 0, a, np.inf), tau)
    return np.minimum(t + tau, later[(k + 1, *index)])


def _arrival_rows(
    d: np.ndarray,
    gap: np.ndarray,
    samples: np.ndarray,
    later: np.ndarray,
    index: tuple[int | np.ndarray, ...],
    row: int | np.ndarray,
    t: float | np.ndarray,
) -> np.ndarray:
    # `_arrival` with departures per source row: each leg interpolates on its source's own
    # times (the same arithmetic, row by row).
    t, row = np.broadcast_arrays(np.asarray(t, dtype=np.float64), np.asarray(row, dtype=np.int64))
    drow = d[row]  # (..., J)
    size = d.shape[1]
    k = (drow <= t[..., None]).sum(axis=-1) - 1
    lo = np.maximum(k, 0)
    a = samples[(lo, *index)]
    if size == 1:
        tau = a
    else:
        b = samples[(np.minimum(lo + 1, size - 1), *index)]
        d_lo = np.take_along_axis(drow, lo[..., None], axis=-1)[..., 0]
        g_lo = np.take_along_axis(gap[row], lo[..., None], axis=-1)[..., 0]
        with np.errstate(invalid="ignore"):
            w = np.fmax((t - d_lo) / g_lo, 0.0)
            tau = a + w * (b - a)
        bad = np.isnan(tau)
        if bad.any():
            tau = np.where(bad, np.where(w == 0, a, np.inf), tau)
    return np.minimum(t + tau, later[(k + 1, *index)])


def _tau_scalar(
    d: list[float], samples: np.ndarray, k: int, index: tuple[int, ...], t: float
) -> float:
    last = len(d) - 1
    lo = min(max(k, 0), last)
    a = float(samples[(lo, *index)])
    if k < 0 or k >= last:
        return a
    b = float(samples[(lo + 1, *index)])
    w = (t - d[lo]) / (d[lo + 1] - d[lo])
    if a != np.inf and b != np.inf:
        return a + w * (b - a)
    return a if w == 0 else np.inf


def _arrive(
    d: list[float], samples: np.ndarray, later: np.ndarray, index: tuple[int, ...], t: float
) -> float:
    t = float(t)
    k = bisect_right(d, t) - 1
    own = t + _tau_scalar(d, samples, k, index, t)
    wait = float(later[(k + 1, *index)])
    return own if own <= wait else wait


def _set_off(
    d: list[float], samples: np.ndarray, later: np.ndarray, index: tuple[int, ...], t: float
) -> float:
    t = float(t)
    k = bisect_right(d, t) - 1
    own = t + _tau_scalar(d, samples, k, index, t)
    wait = float(later[(k + 1, *index)])
    if own <= wait:
        return t
    # The earliest later sample attaining the suffix minimum.
    for q in range(k + 1, len(d)):
        if d[q] + float(samples[(q, *index)]) == wait:
            return d[q]
    return t  # unreachable: inf either way


Replayed = dict[tuple[int, ...], tuple[float, float, float]]
"""Legs executed at their real departures: key -> (ready, set off, arrival), keyed
``(p, i, j)`` for a leg to target ``j`` and ``(k, j)`` for vehicle ``k``'s final leg."""


@dataclass(frozen=True)
class ReplayedLegs(LegFunctions):
    """`LegFunctions` with the legs a plan uses replaced by their replay: the planner searched
    each again at its real departure, so a route chained through this object takes exactly
    the times its drawn legs take (the reported objective is the routes' own time). Every
    other leg, and a replayed one asked at another time, keeps the sampled function.
    ``lower()`` includes the replayed travel times, so the bounds stay below them."""

    legs: Replayed = field(default_factory=dict)
    ends: Replayed = field(default_factory=dict)

    def _hit(self, table: Replayed, key: tuple[int, ...], t: float) -> tuple[float, float] | None:
        got = table.get(key)
        if got is None or abs(float(t) - got[0]) > 1e-6 * max(1.0, abs(got[0])):
            return None
        return got[1], got[2]

    def arrive(self, p: int, i: int, j: int, t: float) -> float:
        hit = self._hit(self.legs, (p, i, j), t)
        return super().arrive(p, i, j, t) if hit is None else hit[1]

    def arrive_end(self, k: int, j: int, t: float) -> float:
        hit = self._hit(self.ends, (k, j), t)
        return super().arrive_end(k, j, t) if hit is None else hit[1]

    def set_off(self, p: int, i: int, j: int, t: float) -> float:
        hit = self._hit(self.legs, (p, i, j), t)
        return super().set_off(p, i, j, t) if hit is None else hit[0]

    def end_set_off(self, k: int, j: int, t: float) -> float:
        hit = self._hit(self.ends, (k, j), t)
        return super().end_set_off(k, j, t) if hit is None else hit[0]

    def lower(self) -> np.ndarray:
        out = super().lower().copy()
        for (p, i, j), (_, off, arrive) in self.legs.items():
            out[p, i, j] = min(out[p, i, j], arrive - off)
        return out

    def lower_end(self) -> np.ndarray:
        out = super().lower_end().copy()
        for (k, j), (_, off, arrive) in self.ends.items():
            out[k, j] = min(out[k, j], arrive - off)
        return out


def with_replayed(functions: LegFunctions, legs: Replayed, ends: Replayed) -> ReplayedLegs:
    """``functions`` with the replayed ``legs`` and final legs ``ends`` (see `ReplayedLegs`)."""
    return ReplayedLegs(functions.departures, functions.times, functions.end_times, legs, ends)
