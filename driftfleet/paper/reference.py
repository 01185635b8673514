"""The paper's published numbers (Bai et al. 2019, Section 7), copied from Tables 1 and 2.

Keys are ``(n, algorithm, |A|)`` with our algorithm names: the paper's GA is ``ga``, its GTAA
(greedy, always move to the nearest target) is ``greedy`` and DTAA is ``dtaa``. The paper ran
Matlab on an Intel Core i5-4590 (3.30 GHz, 8 GB RAM, Windows 7).
"""

from __future__ import annotations

from collections.abc import Mapping

HETEROGENEITIES = (1, 3, 5, 7, 10)
PAPER_MACHINE = "Intel Core i5-4590 3.30 GHz, 8 GB RAM, Matlab, Windows 7"

_TABLE1 = {  # variance of q over 50 scenarios
    (50, "ga"): (0.4975, 0.0210, 0.0036, 0.0025, 0.0015),
    (50, "greedy"): (0.0029, 0.0041, 0.0025, 0.0026, 0.0020),
    (50, "dtaa"): (0.0035, 0.0030, 0.0024, 0.0024, 0.0014),
    (70, "ga"): (0.0515, 0.1015, 0.0453, 0.0257, 0.0018),
    (70, "greedy"): (0.0299, 0.0054, 0.0044, 0.0022, 0.0027),
    (70, "dtaa"): (0.0026, 0.0017, 0.0012, 0.0013, 0.0009),
    (90, "ga"): (0.0297, 0.1086, 0.0700, 0.0570, 0.0262),
    (90, "greedy"): (0.0246, 0.0045, 0.0037, 0.0024, 0.0017),
    (90, "dtaa"): (0.0025, 0.0013, 0.0011, 0.0009, 0.0013),
}

_TABLE2 = {  # mean computation time (s) of the assignment
    (50, "ga"): (37.04, 41.12, 49.66, 58.27, 72.74),
    (50, "greedy"): (0.08, 0.12, 0.17, 0.21, 0.29),
    (50, "dtaa"): (0.19, 0.32, 0.46, 0.60, 0.82),
    (70, "ga"): (65.06, 81.63, 105.94, 128.53, 156.09),
    (70, "greedy"): (0.12, 0.17, 0.24, 0.30, 0.40),
    (70, "dtaa"): (0.29, 0.48, 0.71, 0.93, 1.25),
    (90, "ga"): (104.55, 134.19, 172.45, 213.34, 273.92),
    (90, "greedy"): (0.15, 0.22, 0.31, 0.40, 0.53),
    (90, "dtaa"): (0.38, 1.19, 2.29, 3.20, 4.40),
}


def _by_heterogeneity(
    table: Mapping[tuple[int, str], tuple[float, ...]],
) -> dict[tuple[int, str, int], float]:
    return {
        (n, algorithm, a): value
        for (n, algorithm), values in table.items()
        for a, value in zip(HETEROGENEITIES, values, strict=True)
    }


PAPER_VAR_Q = _by_heterogeneity(_TABLE1)
"""Table 1: variance of q over the 50 scenarios, by ``(n, algorithm, |A|)``."""

PAPER_TIME_S = _by_heterogeneity(_TABLE2)
"""Table 2: mean assignment time in seconds, by ``(n, algorithm, |A|)``."""
