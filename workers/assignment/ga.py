"""The paper's genetic algorithm baseline (Section 7), vectorised with numpy.

Per sub-problem a chromosome is a permutation of the ``|T_q|`` target genes and
``|R_q| - 1`` marker genes (values ``>= |T_q|``); the markers cut it into one route per vehicle
in local vehicle order. Settings follow the paper: population ``3 (|T_q| + |R_q|)``, tournament
selection, crossover rate 0.9, mutation rate 0.1, 350 generations. The paper does not name its
operators; we use binary tournaments (size overridable), order crossover (the segment of one
parent kept in place, the other genes in the second parent's order), swap mutation and one
elite, the textbook choices for permutation-coded VRPs. The whole population is evaluated,
crossed and mutated as arrays, one generation at a time.

With legs in time (a time-varying current) the fitness chains every route at the moments its
legs set off (:func:`fitness_in_time`): the same search, scored in time. The GA still refuses
every other mission constraint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.assignment.problem import Problem
from driftfleet.workers.assignment.split import SubCosts, SubProblem, sub_costs
from driftfleet.workers.errors import AssignmentError

# Upper bounds of the options: far beyond useful settings, low enough that one job cannot
# exhaust a worker's memory (the population is a (population, n + m) int array) or run for
# ever.
MAX_POPULATION = 20_000
MAX_GENERATIONS = 1_000_000
MAX_TOURNAMENT = 100


@dataclass(frozen=True)
class GAParams:
    """GA settings; ``population=None`` means the paper's ``3 (|T_q| + |R_q|)``.

    Raises
    ------
    AssignmentError
        Path ``("options", name)`` for an out-of-range setting.
    """

    population: int | None = None
    generations: int = 350
    crossover: float = 0.9
    mutation: float = 0.1
    tournament: int = 2

    def __post_init__(self) -> None:
        if self.population is not None and not 2 <= self.population <= MAX_POPULATION:
            raise AssignmentError(
                f"population must be between 2 and {MAX_POPULATION}, got {self.population}",
                ("options", "population"),
            )
        if not 0 <= self.generations <= MAX_GENERATIONS:
            raise AssignmentError(
                f"generations must be between 0 and {MAX_GENERATIONS}, got {self.generations}",
                ("options", "generations"),
            )
        for name in ("crossover", "mutation"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise AssignmentError(f"{name} must lie in [0, 1]", ("options", name))
        # Selection draws (2 * population, tournament) entrants per generation.
        top = min(MAX_TOURNAMENT, self.population or MAX_TOURNAMENT)
        if not 1 <= self.tournament <= top:
            bound = f"{MAX_TOURNAMENT}" + (" and the population" if self.population else "")
            raise AssignmentError(
                f"tournament must be between 1 and {top} (at most {bound}), got {self.tournament}",
                ("options", "tournament"),
            )


def fitness(pop: np.ndarray, costs: SubCosts) -> np.ndarray:
    """Total travel time of every chromosome in ``pop`` (``(P, L)`` ints), vectorised."""
    n = costs.n
    size, _length = pop.shape
    marker = pop >= n
    # Markers end a route: genes after the k-th marker belong to local vehicle k.
    vehicle: np.ndarray = np.cumsum(marker, axis=1) - marker
    gene = np.where(marker, 0, pop)
    prev = np.concatenate([np.full((size, 1), n), pop[:, :-1]], axis=1)
    first = prev >= n  # first target of a route: its predecessor is the vehicle's start
    prof = costs.profile[vehicle]
    leg = np.where(
        first,
        costs.start[vehicle, gene],
        costs.between[prof, np.where(first, 0, prev), gene],
    )
    return np.where(marker, 0.0, leg).sum(axis=1)


def fitness_in_time(pop: np.ndarray, costs: SubCosts) -> np.ndarray:
    """Total travel time of every chromosome with legs in time: each route chained gene by
    gene from its vehicle's release, every leg at the moment it sets off, vectorised over
    the population (one step per gene)."""
    n = costs.n
    size, length = pop.shape
    vehicle = np.zeros(size, dtype=np.int64)
    node = np.full(size, n)  # vehicle 0's start
    clock = np.full(size, float(costs.release[0]))
    total = np.zeros(size)
    for col in range(length + 1):
        gene = pop[:, col] if col < length else np.full(size, n)  # a last marker closes up
        marker = gene >= n
        target = np.where(marker, 0, gene)
        arrive = costs.arrival(vehicle, node, target, clock)
        ready = np.maximum(arrive, costs.earliest[target]) + costs.service[target]
        home = costs.end_arrival(vehicle, np.where(node < n, node, 0), clock)
        # A marker ends the route: its finish (the final leg, none for an empty route).
        done = np.where(node < n, home, clock) - costs.release[vehicle]
        total += np.where(marker, done, 0.0)
        vehicle = np.where(marker, np.minimum(vehicle + 1, costs.m - 1), vehicle)
        node = np.where(marker, n + vehicle, target)
        clock = np.where(marker, costs.release[vehicle], ready)
    return total


def _order_crossover(p1: np.ndarray, p2: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    # Keep p1[a:b] in place; fill the other slots left to right with the remaining genes in
    # p2's order. Done for all pairs at once by sorting genes and slots on composite keys.
    size, length = p1.shape
    rows = np.arange(size)[:, None]
    cut = np.sort(rng.integers(0, length + 1, size=(size, 2)), axis=1)
    slot = np.arange(length)[None, :]
    in_seg = (slot >= cut[:, :1]) & (slot < cut[:, 1:])
    pos1 = np.empty_like(p1)
    pos1[rows, p1] = slot
    pos2 = np.empty_like(p2)
    pos2[rows, p2] = slot
    kept = in_seg[rows, pos1]  # gene g lies in p1's segment
    gene_key = np.where(kept, length + pos1, pos2)
    slot_key = np.where(in_seg, length + slot, slot)
    genes = np.argsort(gene_key, axis=1, kind="stable")
    slots = np.argsort(slot_key, axis=1, kind="stable")
    child = np.empty_like(p1)
    child[rows, slots] = genes
    return child


def _tournament(fit: np.ndarray, count: int, k: int, rng: np.random.Generator) -> np.ndarray:
    entrants = rng.integers(0, fit.size, size=(count, k))
    return entrants[np.arange(count), np.argmin(fit[entrants], axis=1)]


def ga_routes(
    costs: SubCosts,
    params: GAParams,
    rng: np.random.Generator,
    on_generation: Callable[[], None] | None = None,
) -> tuple[list[list[int]], int]:
    """Run the GA on one sub-problem; returns local routes and generations run."""
    n, mq = costs.n, costs.m
    length = n + mq - 1
    size = params.population or 3 * (n + mq)
    pop = np.argsort(rng.random((size, length)), axis=1)
    score = fitness if costs.legs is None else fitness_in_time
    fit = score(pop, costs)
    for _ in range(params.generations):
        elite = pop[np.argmin(fit)].copy()
        parents = pop[_tournament(fit, 2 * size, params.tournament, rng)]
        p1, p2 = parents[:size], parents[size:]
        cross = rng.random(size) < params.crossover
        children = p1.copy()
        if cross.any():
            children[cross] = _order_crossover(p1[cross], p2[cross], rng)
        mutate = np.flatnonzero(rng.random(size) < params.mutation)
        if mutate.size and length > 1:
            i = rng.integers(0, length, size=mutate.size)
            j = rng.integers(0, length, size=mutate.size)
            a, b = children[mutate, i], children[mutate, j]
            children[mutate, i], children[mutate, j] = b, a
        children[0] = elite  # elitism: the best never gets lost
        pop = children
        fit = score(pop, costs)
        if on_generation is not None:
            on_generation()
    best = pop[np.argmin(fit)]
    if not np.isfinite(fit.min()):
        raise AssignmentError("ga: no finite assignment found", ("targets",))
    routes: list[list[int]] = [[] for _ in range(mq)]
    v = 0
    for g in best:
        if g >= n:
            v += 1
        else:
            routes[v].append(int(g))
    return routes, params.generations


def solve_ga(
    problem: Problem,
    subs: list[SubProblem],
    params: GAParams,
    seed: int,
    progress: Callable[[float], None] | None = None,
) -> tuple[list[list[int]], int]:
    """GA routes per fleet vehicle; also returns the generations run, summed over
    sub-problems. One generator seeded with ``seed`` drives all sub-problems in order."""
    rng = np.random.default_rng(seed)
    routes: list[list[int]] = [[] for _ in range(problem.n_vehicles)]
    work = [s for s in subs if s.targets]
    total = max(1, params.generations * len(work))
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None and (done % 10 == 0 or done == total):
            progress(done / total)

    iterations = 0
    for sub in work:
        local, gens = ga_routes(sub_costs(problem, sub), params, rng, tick)
        iterations += gens
        for v, route in enumerate(local):
            routes[sub.vehicles[v]] = [sub.targets[r] for r in route]
    return routes, iterations
