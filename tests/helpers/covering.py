"""Covering arrays for the tests that combine features: every pair of values of any two
factors in at least one case, far fewer cases than the full product."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

Pair = tuple[int, str, int, str]


def pairs_of(case: Sequence[str]) -> set[Pair]:
    """The value pairs ``(factor i, value, factor j, value)`` one case covers."""
    return {(i, case[i], j, case[j]) for i, j in itertools.combinations(range(len(case)), 2)}


def every_pair(factors: Sequence[Sequence[str]]) -> set[Pair]:
    """Every pair of values of any two factors."""
    return {
        (i, a, j, b)
        for i, j in itertools.combinations(range(len(factors)), 2)
        for a in factors[i]
        for b in factors[j]
    }


def pairwise(
    factors: Sequence[Sequence[str]],
    valid: Callable[[tuple[str, ...]], bool] | None = None,
) -> list[tuple[str, ...]]:
    """A greedy pairwise covering array: cases from the full product, each chosen to cover
    the most value pairs not yet covered (ties: the product's order), until all are.

    With ``valid`` (a case that runs to an answer, not a refusal), every pair some valid case
    has is covered by a valid case first, so that a refusal never stands in for a combination
    that works; the pairs only refusals have come after."""
    product = list(itertools.product(*factors))
    pairs = every_pair(factors)
    chosen: list[tuple[str, ...]] = []

    def cover(candidates: list[tuple[str, ...]], wanted: set[Pair]) -> None:
        while wanted:
            best = max(candidates, key=lambda c: len(pairs_of(c) & wanted))
            wanted -= pairs_of(best)
            pairs.difference_update(pairs_of(best))
            chosen.append(best)

    if valid is not None:
        runs = [c for c in product if valid(c)]
        cover(runs, set().union(*(pairs_of(c) for c in runs)) & pairs)
    cover(product, set(pairs))
    return chosen
