"""DTAA (Section 5): a round-by-round simulation of the distributed auction of Algorithm 2,
followed by the marginal-cost ordering of eqs. (11)-(12).

Every vehicle ``j`` keeps its own bid list ``c_j``, winner list ``beta_j`` and assigned set
``o_j``. For each auctioned target all vehicles first bid for themselves (eq. 7, infinite
without the capability), then run synchronous rounds in which a vehicle reads only the lists of
its neighbours within ``communication_range`` (eq. 8). Vehicles without the capability still
relay bids, as the paper prescribes, so an ``R_q`` that is not connected on its own still
reaches consensus through the rest of the fleet. A vehicle runs at most ``|R|`` rounds; the
simulation stops earlier once a round changes nobody's lists (that quiescent round is counted,
because its messages were sent). Each vehicle then picks ``r*`` from its *own* lists (eq. 9)
and the winner appends it to ``o_j`` (eq. 10).

Ties are broken lexicographically: a lower bid wins, then a lower vehicle index, and ``r*`` is
the lowest target index among equal bids. With this rule the consensus is the global minimum of
``(bid, vehicle)``, so on a connected network the assignment equals the centralised extended
Prim auction (Theorem 2), which :func:`centralised_assignment` computes for tests.

With mission constraints (service time, recovery points, endurance, makespan) the bids and
the ordering follow the documented extension of :mod:`workers.assignment.insertion`: a vehicle
bids the cheapest feasible insertion into its own ordered route (``inf`` when its endurance
would break), the winner inserts there, and no ordering step follows. The auction itself
(rounds, tie-breaking, consensus) is unchanged. Without constraints the paper's rules run.

Vectorisation: each ``(c_jr, beta_jr)`` pair is always some vehicle's own bid, so a state is
stored as that bid's rank in the per-target order of ``(own bid, vehicle)``; a round is then a
single integer ``min`` over neighbours.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

from driftfleet.workers.assignment.insertion import InsertionRoutes
from driftfleet.workers.assignment.ordering import order_targets
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, infeasible, sub_costs
from driftfleet.workers.errors import AssignmentError


@dataclass(frozen=True)
class AuctionResult:
    """Assigned targets per local vehicle, in the order won, plus communication stats and the
    targets nobody could bid for (only with endurances; otherwise that is an error)."""

    assigned: tuple[tuple[int, ...], ...]
    rounds: int
    messages: int
    unassigned: tuple[int, ...] = ()


def communication_graph(positions: np.ndarray, communication_range: float | None) -> np.ndarray:
    """Boolean ``(m, m)`` adjacency ``dis(i, j) <= l``, self-loops included (``R_N^j`` holds
    ``j`` itself in Algorithm 2)."""
    m = positions.shape[0]
    if communication_range is None:
        return np.ones((m, m), dtype=bool)
    d = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    return d <= communication_range


def connecting_range(positions: np.ndarray) -> float:
    """Smallest communication range that connects all vehicles: the longest edge of the
    Euclidean minimum spanning tree (Prim, O(m^2))."""
    m = positions.shape[0]
    if m <= 1:
        return 0.0
    d = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    in_tree = np.zeros(m, dtype=bool)
    in_tree[0] = True
    best = d[0].copy()
    longest = 0.0
    for _ in range(m - 1):
        cand = np.where(in_tree, np.inf, best)
        k = int(np.argmin(cand))
        longest = max(longest, float(cand[k]))
        in_tree[k] = True
        best = np.minimum(best, d[k])
    return longest


def check_connected(problem: Problem) -> np.ndarray:
    """Return the communication adjacency, or raise if the network is disconnected.

    Raises
    ------
    AssignmentError
        With path ``("communication_range",)``; the message lists the components by vehicle
        id and the smallest range that would connect them.
    """
    adj = communication_graph(problem.vehicle_positions, problem.communication_range)
    count, labels = connected_components(adj, directed=False)
    if count > 1:
        groups = [
            "[" + ", ".join(problem.vehicle_ids[k] for k in np.flatnonzero(labels == c)) + "]"
            for c in range(count)
        ]
        need = connecting_range(problem.vehicle_positions)
        raise AssignmentError(
            f"the communication network with range {problem.communication_range:g} m is "
            f"disconnected into {count} components: {', '.join(groups)}; a communication_range "
            f"of at least {need:.6g} m would connect them",
            ("communication_range",),
        )
    return adj


def distributed_auction(
    costs: SubCosts,
    members: np.ndarray,
    adjacency: np.ndarray,
    routes: InsertionRoutes | None = None,
) -> AuctionResult:
    """Simulate Algorithm 2 for one sub-problem over the whole fleet.

    Parameters
    ----------
    costs : SubCosts
        Local costs of the sub-problem (``R_q`` in local indices ``0..mq-1``).
    members : numpy.ndarray
        ``(mq,)`` fleet indices of the local vehicles, ascending.
    adjacency : numpy.ndarray
        ``(m, m)`` boolean communication graph of the whole fleet, self-loops included.
    routes : InsertionRoutes, optional
        With mission constraints: the vehicles' ordered routes, which supply the bids and
        receive every won target; targets nobody can fit end the auction and are returned.

    Raises
    ------
    AssignmentError
        If no vehicle can reach any remaining target (path ``("targets",)``).
    """
    m = adjacency.shape[0]
    nq = costs.n
    # own[i, r]: eq. (7) for every fleet vehicle; infinite without the capability.
    own = np.full((m, nq), np.inf)
    rebid: Callable[[int, int], None]
    if routes is None:
        own[members] = costs.start

        def rebid(v: int, r_star: int) -> None:
            own[members[v]] = np.minimum(own[members[v]], costs.vehicle_between(v)[r_star])
    else:
        own[members] = np.vstack([routes.bids(v) for v in range(costs.m)])

        def rebid(v: int, r_star: int) -> None:
            routes.insert(v, r_star)
            own[members[v]] = routes.bids(v)
    local_of = {int(g): v for v, g in enumerate(members)}
    assigned: list[list[int]] = [[] for _ in members]
    unassigned = np.arange(nq)
    rounds = messages = 0
    per_round = int(adjacency.sum()) - m
    # CSR neighbour lists: a round is a gather of the neighbours' states and a segmented min
    # (O(edges x U) instead of the dense O(m^2 x U)); it reads the same sets, so the result
    # is the same. A vehicle without neighbours (no self-loop) keeps the sentinel m.
    rows, nbr_idx = np.nonzero(adjacency)
    degree = np.bincount(rows, minlength=m)
    seg_start = np.concatenate([[0], np.cumsum(degree)[:-1]])
    lonely = degree == 0
    while unassigned.size:
        bids = own[:, unassigned]
        # order[:, r] lists vehicles by (bid, index); rank is its inverse permutation.
        order = np.argsort(bids, axis=0, kind="stable")
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, np.arange(m)[:, None], axis=0)
        state = rank  # vehicle j holds its own bid: beta_jr = j
        for _ in range(m):
            new = _neighbour_min(state, nbr_idx, seg_start, lonely, m)
            rounds += 1
            messages += per_round
            if np.array_equal(new, state):
                break
            state = new
        cols = np.arange(unassigned.size)
        beta = order[state, cols[None, :]]  # (m, U): winner each vehicle believes in
        c = bids[beta, cols[None, :]]
        pick = np.argmin(c, axis=1)  # each vehicle's own r* (eq. 9), lowest index on ties
        if not (pick == pick[0]).all():
            raise RuntimeError("DTAA vehicles disagree on r*; the network is not connected")
        u = int(pick[0])
        if not np.isfinite(c[0, u]):
            if routes is not None:
                break
            raise AssignmentError("no vehicle can reach any of the remaining targets", ("targets",))
        winner = int(beta[0, u])
        r_star = int(unassigned[u])
        v = local_of[winner]
        assigned[v].append(r_star)
        rebid(v, r_star)
        unassigned = np.delete(unassigned, u)
    return AuctionResult(
        tuple(tuple(a) for a in assigned), rounds, messages, tuple(int(j) for j in unassigned)
    )


def _neighbour_min(
    state: np.ndarray, nbr_idx: np.ndarray, seg_start: np.ndarray, lonely: np.ndarray, m: int
) -> np.ndarray:
    """``out[j] = min(state[i] for i in neighbours(j))`` row-wise; ``m`` for no neighbour."""
    out = np.full_like(state, m)
    if nbr_idx.size:
        # Starts of the non-empty segments only: strictly increasing, each segment running to
        # the next start (empty segments hold no entries, so they cut nothing short).
        out[~lonely] = np.minimum.reduceat(state[nbr_idx], seg_start[~lonely], axis=0)
    return out


def centralised_assignment(costs: SubCosts) -> tuple[tuple[int, ...], ...]:
    """The centralised equivalent of the auction (Theorem 2): the extended Prim election of
    Algorithm 1 with each vehicle's own profile and DTAA's tie-breaking.

    Raises
    ------
    AssignmentError
        If no vehicle can reach any remaining target.
    """
    own = costs.start.copy()
    assigned: list[list[int]] = [[] for _ in range(costs.m)]
    free = np.ones(costs.n, dtype=bool)
    for _ in range(costs.n):
        masked = np.where(free[None, :], own, np.inf)
        # Transposed so that argmin's row-major tie order is (target, vehicle).
        r, v = np.unravel_index(int(np.argmin(masked.T)), masked.T.shape)
        if not np.isfinite(masked[v, r]):
            raise AssignmentError("no vehicle can reach any of the remaining targets", ("targets",))
        assigned[int(v)].append(int(r))
        free[r] = False
        own[v] = np.minimum(own[v], costs.vehicle_between(int(v))[r])
    return tuple(tuple(a) for a in assigned)


def order_assignment(costs: SubCosts, assigned: tuple[tuple[int, ...], ...]) -> list[list[int]]:
    """Apply eqs. (11)-(12) to every vehicle's assigned set; local indices in and out."""
    return [
        order_targets(costs.start[v], costs.vehicle_between(v), assigned[v]) for v in range(costs.m)
    ]


def solve_dtaa(problem: Problem, subs: list[SubProblem]) -> tuple[list[list[int]], int, int]:
    """Run DTAA on every sub-problem.

    Returns
    -------
    routes : list of list of int
        Per fleet vehicle, ordered global target indices.
    rounds, messages : int
        Synchronous communication rounds and point-to-point messages, summed over all
        auctions of all sub-problems.

    Raises
    ------
    AssignmentError
        If the communication network is disconnected, or a target cannot be reached.
    InfeasibleError
        If with endurances some targets fit no vehicle's route.
    """
    adjacency = check_connected(problem)
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    rounds = messages = 0
    for sub in subs:
        if not sub.targets:
            continue
        costs = sub_costs(problem, sub)
        members = np.asarray(sub.vehicles, dtype=np.int64)
        grown = InsertionRoutes(costs, problem.objective) if problem.constrained else None
        result = distributed_auction(costs, members, adjacency, grown)
        rounds += result.rounds
        messages += result.messages
        if result.unassigned:
            raise infeasible(
                problem, sub, list(result.unassigned),
                "dtaa's insertion auction found no vehicle whose endurance fits them (a "
                "complete assignment may still exist: try exact or hgs)",
            )
        ordered = grown.routes if grown is not None else order_assignment(costs, result.assigned)
        for v, route in enumerate(ordered):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes, rounds, messages
