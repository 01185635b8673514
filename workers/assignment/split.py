"""Decoupling by capability (Section 4): one sub-problem ``(T_q, R_q)`` per capability.

Each vehicle has exactly one capability, so the sub-problems share no vehicle and the total
travel time (eq. 2) is the sum of the sub-problems' travel times. A target demanding several
capabilities appears in several sub-problems (Remark 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from driftfleet.workers.assignment.leg_functions import LegFunctions
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.schedule import Schedule, ScheduleFlags, chain, chain_at
from driftfleet.workers.errors import AssignmentError, InfeasibleError, UnreachableError
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, csgraph_from_dense, shortest_path


@dataclass(frozen=True)
class SubProblem:
    """Targets ``T_q`` demanding ``capability`` and the vehicles ``R_q`` that have it.

    Attributes
    ----------
    capability : str
    targets : tuple of int
        Global target indices, ascending.
    vehicles : tuple of int
        Global vehicle indices, ascending.
    """

    capability: str
    targets: tuple[int, ...]
    vehicles: tuple[int, ...]


@dataclass(frozen=True)
class SubCosts(ScheduleFlags):
    """Travel times of one sub-problem in local indices (targets ``0..nq-1``, vehicles
    ``0..mq-1``), kept per speed profile so that large fleets do not copy a matrix per
    vehicle.

    Attributes
    ----------
    start : numpy.ndarray
        ``(mq, nq)``: vehicle ``v``'s start to target ``j``, with ``v``'s own profile.
    between : numpy.ndarray
        ``(Pq, nq, nq)``: target to target, one slice per profile used in ``R_q``.
    profile : numpy.ndarray
        ``(mq,)`` index into ``between`` for each local vehicle.
    service : numpy.ndarray
        ``(nq,)`` service time of each target (default 0).
    end : numpy.ndarray
        ``(mq, nq)``: target ``j`` to vehicle ``v``'s recovery point (default 0: open).
    endurance : numpy.ndarray
        ``(mq,)`` longest route duration, travel plus service (default ``inf``).
    earliest, latest : numpy.ndarray
        ``(nq,)`` time window of each target (default 0 and ``inf``).
    prize : numpy.ndarray
        ``(nq,)`` prize of each target, ``inf`` when required (default).
    release : numpy.ndarray
        ``(mq,)`` release time of each vehicle (default 0).
    legs : LegFunctions or None
        In time: the legs as functions of the departure in local numbering (targets
        ``0..nq-1``, then vehicle ``v``'s start at ``nq + v``, whose row holds ``v``'s own
        profile in every slice of ``between``'s profiles), end legs per local vehicle.
        ``start``, ``between`` and ``end`` are then its lower envelope. ``None``: frozen.

    Every solver reaches a leg through :meth:`arrival` and :meth:`end_arrival` (arrays) or
    :meth:`schedule` (one route), which chain the legs in time when ``legs`` is set and add
    the fixed times otherwise, float for float as before.
    """

    start: np.ndarray
    between: np.ndarray
    profile: np.ndarray
    # None means the default; __post_init__ always stores an array, hence the typing.
    service: np.ndarray = None  # type: ignore[assignment]
    end: np.ndarray = None  # type: ignore[assignment]
    endurance: np.ndarray = None  # type: ignore[assignment]
    earliest: np.ndarray = None  # type: ignore[assignment]
    latest: np.ndarray = None  # type: ignore[assignment]
    prize: np.ndarray = None  # type: ignore[assignment]
    release: np.ndarray = None  # type: ignore[assignment]
    legs: LegFunctions | None = None

    def __post_init__(self) -> None:
        mq, nq = self.start.shape
        for name, value in (
            ("service", np.zeros(nq)),
            ("end", np.zeros((mq, nq))),
            ("endurance", np.full(mq, np.inf)),
            ("earliest", np.zeros(nq)),
            ("latest", np.full(nq, np.inf)),
            ("prize", np.full(nq, np.inf)),
            ("release", np.zeros(mq)),
        ):
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)

    @property
    def time_dependent(self) -> bool:
        """Whether the legs are functions of the departure time."""
        return self.legs is not None

    @cached_property
    def _static(self) -> np.ndarray:
        # (Pq, nq + mq, nq): the fixed legs in the numbering of `legs` (starts as rows).
        starts = np.broadcast_to(self.start, (self.between.shape[0], self.m, self.n))
        return np.concatenate([self.between, starts], axis=1)

    def arrival(
        self,
        v: int | np.ndarray,
        i: int | np.ndarray,
        j: int | np.ndarray,
        t: float | np.ndarray,
    ) -> np.ndarray:
        """Arrival at local target ``j`` of local vehicle ``v`` leaving node ``i`` (a local
        target, or ``nq + v`` for its start) when ready at ``t``; arguments broadcast."""
        p = self.profile[v]
        if self.legs is None:
            return np.asarray(t) + self._static[p, i, j]
        return self.legs.arrival(p, i, j, t)

    def end_arrival(
        self, v: int | np.ndarray, j: int | np.ndarray, t: float | np.ndarray
    ) -> np.ndarray:
        """Arrival of local vehicle ``v`` at its recovery point leaving target ``j`` at ``t``
        (``t`` itself for an open route)."""
        if self.legs is None:
            return np.asarray(t) + self.end[v, j]
        return self.legs.end_arrival(v, j, t)

    def arrive(self, v: int, i: int, j: int, t: float) -> float:
        """:meth:`arrival` of one leg at one time, as a float (the scalar path)."""
        p = int(self.profile[v])
        if self.legs is None:
            return float(t) + float(self._static[p, i, j])
        return self.legs.arrive(p, i, j, t)

    def arrive_end(self, v: int, j: int, t: float) -> float:
        """:meth:`end_arrival` of one final leg at one time, as a float."""
        if self.legs is None:
            return float(t) + float(self.end[v, j])
        return self.legs.arrive_end(v, j, t)

    def schedule(self, v: int, route: tuple[int, ...] | list[int]) -> Schedule:
        """The timed visit of local vehicle ``v`` along ``route`` (local target indices)."""
        r = np.asarray(route, dtype=np.int64)
        if r.size == 0:
            return chain(float(self.release[v]), [], [], [], [], 0.0)
        if self.legs is not None:
            return self._schedule_in_time(v, [int(x) for x in r])
        between = self.vehicle_between(v)
        legs = np.concatenate([[self.start[v, r[0]]], between[r[:-1], r[1:]]])
        return chain(
            float(self.release[v]),
            legs,
            self.service[r],
            self.earliest[r],
            self.latest[r],
            float(self.end[v, r[-1]]),
        )

    def _schedule_in_time(self, v: int, route: list[int]) -> Schedule:
        legs = self.legs
        assert legs is not None
        p = int(self.profile[v])
        nodes = [self.n + v, *route[:-1]]
        last = route[-1]
        return chain_at(
            float(self.release[v]),
            len(route),
            lambda i, now: legs.arrive(p, nodes[i], route[i], now),
            self.service[route],
            self.earliest[route],
            self.latest[route],
            lambda now: legs.arrive_end(v, last, now),
            lambda i, now: legs.set_off(p, nodes[i], route[i], now),
            lambda now: legs.end_set_off(v, last, now),
        )

    @property
    def n(self) -> int:
        return self.start.shape[1]

    @property
    def m(self) -> int:
        return self.start.shape[0]

    def vehicle_between(self, v: int) -> np.ndarray:
        """``(nq, nq)`` target-to-target times for local vehicle ``v``."""
        return self.between[self.profile[v]]

    def route_time(self, v: int, route: tuple[int, ...] | list[int]) -> float:
        """Travel time of local vehicle ``v`` along ``route`` (local target indices)."""
        if len(route) == 0:
            return 0.0
        r = np.asarray(route, dtype=np.int64)
        legs = self.vehicle_between(v)[r[:-1], r[1:]]
        return float(self.start[v, r[0]] + legs.sum())

    def route_duration(self, v: int, route: tuple[int, ...] | list[int]) -> float:
        """Travel plus service time of local vehicle ``v`` along ``route``, final leg to its
        recovery point included; 0 for an empty route (the vehicle stays put)."""
        if len(route) == 0:
            return 0.0
        if self.clocked:
            return self.schedule(v, route).duration
        r = np.asarray(route, dtype=np.int64)
        return self.route_time(v, route) + float(self.service[r].sum()) + float(self.end[v, r[-1]])

    def finish(self, v: int, route: tuple[int, ...] | list[int]) -> float:
        """When local vehicle ``v`` finishes ``route``: release plus duration (0 if empty)."""
        return float(self.release[v]) + self.route_duration(v, route) if len(route) else 0.0

    def earliest_arrival(self) -> np.ndarray:
        """``(mq, nq)`` lower bound on when vehicle ``v`` can reach target ``j``: its release
        plus the shortest chain of legs (serving every target passed, windows relaxed) from
        its start; valid on any matrix, triangle inequality or not."""
        out = np.full((self.m, self.n), np.inf)
        for p in range(self.between.shape[0]):
            # Leaving target k costs its service, then the leg: w[k, j] = s_k + t(k, j).
            w = self.service[:, None] + self.between[p]
            np.fill_diagonal(w, np.inf)
            dist = shortest_path(csgraph_from_dense(w, null_value=np.inf), directed=True)
            for v in np.flatnonzero(self.profile == p):
                via = (self.start[v][:, None] + dist).min(axis=0)  # first target k, then on
                out[v] = self.release[v] + np.minimum(self.start[v], via)
        return out

    def alone(self) -> np.ndarray:
        """``(mq, nq)`` duration of the route of vehicle ``v`` serving target ``j`` alone."""
        return self.start + self.service[None, :] + self.end

    def visit_bound(self) -> np.ndarray:
        """``(mq, nq)`` lower bound on the duration of any route of vehicle ``v`` that visits
        target ``j``: the shortest chain of legs from ``v``'s start to ``j`` (through any
        targets, ``v``'s profile), ``j``'s service, and the shortest chain from ``j`` to the
        recovery point. Equal to :meth:`alone` when the times obey the triangle inequality;
        below it on a given matrix that does not (a detour through another target can be
        quicker than the direct leg), where :meth:`alone` would not be a bound."""
        out = np.empty((self.m, self.n))
        for p in range(self.between.shape[0]):
            dense = np.array(self.between[p], dtype=np.float64, copy=True)
            np.fill_diagonal(dense, np.inf)
            # null_value=inf keeps legs of 0 s (co-located targets) as edges.
            graph = csgraph_from_dense(dense, null_value=np.inf)
            closure = np.minimum(shortest_path(graph, method="D", directed=True), dense)
            for v in np.flatnonzero(self.profile == p):
                to_j = (self.start[v][:, None] + closure).min(axis=0)
                from_j = (closure + self.end[v][None, :]).min(axis=1)
                out[v] = (
                    np.minimum(to_j, self.start[v]) + self.service + np.minimum(from_j, self.end[v])
                )
        return out

    def min_between(self) -> np.ndarray:
        """Per edge the minimum over the profiles in ``R_q``: the graph ``G_q`` the bounds
        use, which stays a relaxation with heterogeneous speeds."""
        return self.between.min(axis=0)


def split(problem: Problem) -> list[SubProblem]:
    """Split ``problem`` into one :class:`SubProblem` per vehicle capability.

    Capabilities appear in order of first use by a vehicle; a capability no target demands
    yields a sub-problem without targets (its vehicles stay put).

    Raises
    ------
    AssignmentError
        If a target demands a capability no vehicle has (path ``("targets", i, "demands",
        j)``).
    UnreachableError
        If a demanded target cannot be reached by any vehicle of that capability over finite
        legs through the sub-problem's targets (see :func:`servable`), path ``("targets", i,
        "demands", j)``.
    """
    caps: dict[str, list[int]] = {}
    for k, cap in enumerate(problem.capabilities):
        caps.setdefault(cap, []).append(k)
    members: dict[str, list[int]] = {cap: [] for cap in caps}
    for i, demand in enumerate(problem.demands):
        for j, cap in enumerate(demand):
            if cap not in caps:
                raise AssignmentError(
                    f"target {problem.target_ids[i]!r} demands capability {cap!r}, which no "
                    f"vehicle has (vehicle capabilities: {sorted(caps)})",
                    ("targets", i, "demands", j),
                )
            members[cap].append(i)
    subs = [SubProblem(cap, tuple(members[cap]), tuple(caps[cap])) for cap in caps]
    for sub in subs:
        _check_reachable(problem, sub)
    for sub in subs:
        _check_endurance(problem, sub)
    for sub in subs:
        _check_windows(problem, sub)
    return subs


def infeasible(
    problem: Problem,
    sub: SubProblem,
    local: list[int] | np.ndarray,
    why: str,
    proven: bool = False,
) -> InfeasibleError:
    """The error for targets ``local`` (local indices) of ``sub`` left unserved: names them,
    the capability and the vehicles that could not take them, and says ``why``; ``proven``
    when no assignment can exist."""
    ids = [problem.target_ids[sub.targets[j]] for j in local]
    vehicles = [problem.vehicle_ids[k] for k in sub.vehicles]
    first = sub.targets[int(local[0])] if len(local) else None
    return InfeasibleError(
        f"targets {ids} (capability {sub.capability!r}, vehicles {vehicles}) cannot be "
        f"served: {why}",
        ("targets", first) if first is not None else ("targets",),
        proven=proven,
    )


def _check_endurance(problem: Problem, sub: SubProblem) -> None:
    # A target no vehicle can serve even on a route of its own is certainly infeasible,
    # whatever the algorithm: say so before any solver runs.
    if not sub.targets or not np.isfinite(problem.endurance[list(sub.vehicles)]).any():
        return
    costs = sub_costs(problem, sub)
    fits = costs.visit_bound() <= costs.endurance[:, None]
    lonely = np.flatnonzero(~fits.any(axis=0) & ~np.isfinite(costs.prize))
    if lonely.size:
        raise infeasible(
            problem,
            sub,
            lonely,
            "no vehicle's endurance covers even a route to that target alone (travel, "
            "service and the leg to its recovery point)",
            proven=True,
        )


def _check_windows(problem: Problem, sub: SubProblem) -> None:
    # A required target whose window closes before any vehicle can possibly get there is
    # infeasible whatever the algorithm; the arrival bound is valid on any matrix.
    if not sub.targets or not np.isfinite(problem.latest[list(sub.targets)]).any():
        return
    costs = sub_costs(problem, sub)
    arrive = costs.earliest_arrival().min(axis=0)
    late = np.flatnonzero((arrive > costs.latest) & ~np.isfinite(costs.prize))
    if late.size:
        detail = ", ".join(
            f"{problem.target_ids[sub.targets[j]]} at {arrive[j]:.6g} s > {costs.latest[j]:g} s"
            for j in late
        )
        raise infeasible(
            problem,
            sub,
            late,
            "no vehicle can arrive before their time windows close (earliest possible "
            f"arrival after the mission start, then the window's latest: {detail})",
            proven=True,
        )


def sub_costs(problem: Problem, sub: SubProblem) -> SubCosts:
    """Extract the local travel-time arrays of ``sub`` (see :class:`SubCosts`)."""
    targets = np.asarray(sub.targets, dtype=np.int64)
    vehicles = np.asarray(sub.vehicles, dtype=np.int64)
    vprof = problem.profiles[vehicles]
    used, local = np.unique(vprof, return_inverse=True)
    rows = problem.n_targets + vehicles
    start = problem.times[vprof[:, None], rows[:, None], targets[None, :]]
    between = problem.times[used][:, targets][:, :, targets]
    legs = None
    if problem.time_dependent:
        assert problem.in_time is not None
        timed = problem.in_time.times  # (J, P, n + m, n)
        btw = timed[:, used][:, :, targets][:, :, :, targets]
        own = timed[:, vprof, rows][:, :, targets]  # (J, mq, nq), each start its own profile
        own = np.broadcast_to(own[:, None], (own.shape[0], len(used), *own.shape[1:]))
        legs = LegFunctions(
            problem.in_time.sources(np.concatenate([targets, rows])),
            np.concatenate([btw, own], axis=2),
            problem.in_time.end_times[:, vehicles][:, :, targets],
        )
    return SubCosts(
        start=np.ascontiguousarray(start, dtype=np.float64).reshape(len(vehicles), len(targets)),
        between=np.ascontiguousarray(between, dtype=np.float64).reshape(
            len(used), len(targets), len(targets)
        ),
        profile=local.astype(np.int64).reshape(-1),
        service=problem.service[targets],
        end=problem.end_times[vehicles][:, targets].reshape(len(vehicles), len(targets)),
        endurance=problem.endurance[vehicles],
        earliest=problem.earliest[targets],
        latest=problem.latest[targets],
        prize=problem.prize[targets],
        release=problem.release[vehicles],
        legs=legs,
    )


def servable(costs: SubCosts) -> np.ndarray:
    """``(nq,)`` mask of the targets some vehicle of the sub-problem can reach.

    Vehicle ``v`` reaches target ``j`` if a chain of finite legs leads from its start to
    ``j`` through targets of the sub-problem, every leg at ``v``'s own speed profile. This
    is necessary for a target to be served (a route is such a chain); for a caller-given
    matrix it is not sufficient (one vehicle cannot take two branches of a fork), and then
    the solvers report that no finite solution exists.

    Vehicles sharing a profile share the target-to-target graph, so the search runs once
    per profile, from a super-source joined to every start of that profile.
    """
    nq = costs.n
    reached = np.zeros(nq, dtype=bool)
    if nq == 0:
        return reached
    off_diagonal = ~np.eye(nq, dtype=bool)
    for p in range(costs.between.shape[0]):
        starts = np.isfinite(costs.start[costs.profile == p]).any(axis=0)  # (nq,)
        if not starts.any():
            continue
        src, dst = np.nonzero(np.isfinite(costs.between[p]) & off_diagonal)
        src = np.concatenate([np.full(int(starts.sum()), nq), src])  # node nq: super-source
        dst = np.concatenate([np.flatnonzero(starts), dst])
        graph = csr_matrix((np.ones(src.size, dtype=np.int8), (src, dst)), shape=(nq + 1, nq + 1))
        order = breadth_first_order(graph, nq, directed=True, return_predecessors=False)
        reached[order[order < nq]] = True
    return reached


def _check_reachable(problem: Problem, sub: SubProblem) -> None:
    # A target no vehicle of its sub-problem reaches can never be served; naming it here
    # beats a solver returning an infinite objective.
    if not sub.targets:
        return
    costs = sub_costs(problem, sub)
    # An optional target nobody reaches is simply skipped.
    for j in np.flatnonzero(~servable(costs) & ~np.isfinite(costs.prize))[:1]:
        i = sub.targets[j]
        raise UnreachableError(
            f"target {problem.target_ids[i]!r} cannot be reached by any vehicle with "
            f"capability {sub.capability!r}",
            ("targets", i, "demands", problem.demands[i].index(sub.capability)),
        )
