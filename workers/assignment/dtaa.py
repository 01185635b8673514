"""DTAA (Section 5): an exact simulation of the distributed auction of Algorithm 2 (every
vehicle's lists, the synchronous rounds and the messages), followed by the marginal-cost
ordering of eqs. (11)-(12).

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

Simulation: after ``k`` synchronous rounds a vehicle holds the best ``(bid, vehicle)`` within
``k`` hops of itself, so the rounds of one auction are fixed by the hop distances from the
winning vehicles (:func:`_quiescent_round`) and the consensus by each target's best bid. The
auction therefore keeps, per target, only that best bid and its vehicle, updated from the
winner's row after each election: O(n) per auctioned target instead of O(edges x n) per round,
with exactly the lists, rounds and messages of the round-by-round exchange (the tests compare
it with one).

With mission constraints (service time, recovery points, endurance, makespan) the bids and
the ordering follow the documented extension of :mod:`workers.assignment.insertion` (with
time windows, release times or prizes, :mod:`workers.assignment.scheduled_insertion`, whose
winner may also decline an optional target not worth its prize): a vehicle
bids the cheapest feasible insertion into its own ordered route (``inf`` when its endurance
would break), the winner inserts there, and no ordering step follows. The auction itself
(rounds, tie-breaking, consensus) is unchanged; since an insertion can also raise the winner's
other bids, the consensus is then taken afresh over every vehicle after each election.
Without constraints the paper's rules run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from driftfleet.workers.assignment.insertion import InsertionRoutes
from driftfleet.workers.assignment.ordering import order_targets
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.scheduled_insertion import ScheduledInsertion
from driftfleet.workers.assignment.split import SubCosts, SubProblem, infeasible, sub_costs
from driftfleet.workers.errors import AssignmentError
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, shortest_path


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
    routes: InsertionRoutes | ScheduledInsertion | None = None,
) -> AuctionResult:
    """Simulate Algorithm 2 for one sub-problem over the whole fleet.

    Parameters
    ----------
    costs : SubCosts
        Local costs of the sub-problem (``R_q`` in local indices ``0..mq-1``).
    members : numpy.ndarray
        ``(mq,)`` fleet indices of the local vehicles, ascending.
    adjacency : numpy.ndarray
        ``(m, m)`` boolean communication graph of the whole fleet, self-loops included; it
        must be connected (:func:`check_connected`).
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
    members = np.asarray(members, dtype=np.int64)
    # quiet[w]: the round in which the lists stop changing when vehicle w holds the best bid
    # (its eccentricity + 1, see _quiescent_round).
    quiet = _quiescent_round(adjacency)
    per_round = int(adjacency.sum()) - m
    # own[v, r]: eq. (7) for the local vehicles; the other vehicles bid +inf and only relay.
    own = (
        np.array(costs.start, dtype=np.float64, copy=True)
        if routes is None
        else np.vstack([routes.bids(v) for v in range(costs.m)])
    )
    # The consensus value of every target: the least (bid, fleet index) over the fleet. A
    # target nobody bids finitely on is held by fleet vehicle 0 (the lowest index among
    # equal +inf bids), so its round count is vehicle 0's.
    best = own.min(axis=0)
    holder = np.where(np.isfinite(best), members[np.argmin(own, axis=0)], 0)
    free = np.ones(nq, dtype=bool)
    assigned: list[list[int]] = [[] for _ in members]
    rounds = messages = 0
    for _ in range(nq):
        # Every vehicle ends the rounds holding the consensus (bid, winner) of every free
        # target, so each picks the same r* (eq. 9): the least bid, lowest target on ties.
        step = int(quiet[holder[free]].max())
        rounds += step
        messages += step * per_round
        bids = np.where(free, best, np.inf)
        u = int(np.argmin(bids))
        if not np.isfinite(bids[u]):
            if routes is not None:
                break
            raise AssignmentError("no vehicle can reach any of the remaining targets", ("targets",))
        winner = int(holder[u])
        v = int(np.searchsorted(members, winner))
        assigned[v].append(u)
        free[u] = False
        if routes is None:
            # Eq. (10): the winner now bids from its new end; only its row can improve a
            # target's consensus, and a tie goes to the lower fleet index.
            own[v] = np.minimum(own[v], costs.vehicle_between(v)[u])
            better = (own[v] < best) | ((own[v] == best) & (winner < holder))
            best = np.where(better, own[v], best)
            holder = np.where(better, winner, holder)
        elif routes.declines(v, u, float(bids[u])):
            assigned[v].pop()  # an optional target not worth its insertion: skipped for good
        else:
            # An insertion can raise the winner's other bids too: the consensus afresh.
            routes.insert(v, u)
            own[v] = routes.bids(v)
            best = own.min(axis=0)
            holder = np.where(np.isfinite(best), members[np.argmin(own, axis=0)], 0)
    left = () if routes is None else tuple(int(j) for j in np.flatnonzero(free))
    return AuctionResult(tuple(tuple(a) for a in assigned), rounds, messages, left)


def _quiescent_round(adjacency: np.ndarray) -> np.ndarray:
    """``(m,)``: the synchronous round in which nobody's lists change any more, given the
    vehicle whose bid wins.

    In a round every vehicle keeps the least (bid, vehicle) among its own lists and its
    neighbours' (eq. 8), so after ``k`` rounds vehicle ``j`` holds the best bid within ``k``
    hops of itself. The winning bid therefore reaches the last vehicle after as many rounds as
    the winner's eccentricity (hops to the farthest vehicle), every earlier round changes
    somebody's list (the vehicles at exactly that many hops from the winner), and one more,
    quiescent round is sent before everybody stops. Rounds are per target the same, and an
    auction lasts as long as its slowest target.
    """
    hops = shortest_path(csr_matrix(adjacency), method="D", directed=True, unweighted=True)
    if not np.isfinite(hops).all():
        raise RuntimeError("DTAA vehicles disagree on r*; the network is not connected")
    # hops[j, w]: rounds until j hears w (j reads its neighbours i with adjacency[j, i]).
    return hops.max(axis=0).astype(np.int64) + 1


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
        grown: InsertionRoutes | ScheduledInsertion | None = None
        if problem.scheduled:
            grown = ScheduledInsertion(costs, problem.objective)
        elif problem.constrained:
            grown = InsertionRoutes(costs, problem.objective)
        result = distributed_auction(costs, members, adjacency, grown)
        rounds += result.rounds
        messages += result.messages
        # Optional targets nobody could fit are skipped; required ones are reported.
        left = [j for j in result.unassigned if not np.isfinite(costs.prize[j])]
        if left:
            raise infeasible(
                problem,
                sub,
                left,
                "dtaa's insertion auction found no vehicle whose endurance and time windows "
                "fit them (a complete assignment may still exist: try exact or hgs)",
            )
        ordered = grown.routes if grown is not None else order_assignment(costs, result.assigned)
        for v, route in enumerate(ordered):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes, rounds, messages
