"""Grid times against the closed-form optimum in a uniform current."""

import numpy as np
import pytest
from driftfleet.workers.planning import (
    PlanningSpec,
    Region,
    UniformField,
    build_graph,
    offsets,
    target_fields,
    times_from,
)

from benchmarks.zermelo import uniform_time as oracle_time

from .helpers import stencil_gauge

CELL = 10.0
V = 1.0
# The issue's worst cases at |w| = 0.54 v ("about 14 %, 4.6 %, 2.2 %"); the maxima over
# current orientation and course are 13.84 %, 4.61 % and 2.19 %.
ISSUE_AT_054 = {8: 0.14, 16: 0.046, 32: 0.022}
WORST_AT_054 = {8: 0.13845, 16: 0.04606, 32: 0.02191}


def _ring(radius_cells, n_dirs, centre=(500.0, 500.0), phase=0.0):
    ang = phase + np.linspace(0, 2 * np.pi, n_dirs, endpoint=False)
    return np.asarray(centre) + radius_cells * CELL * np.column_stack([np.cos(ang), np.sin(ang)])


def _graph(stencil, w):
    spec = PlanningSpec(Region(0, 0, 1000, 1000), CELL, stencil, UniformField(tuple(w)))
    return build_graph(spec, V)


@pytest.mark.parametrize("stencil", [8, 16, 32])
@pytest.mark.parametrize("ratio", [0.0, 0.3, 0.54, 0.9])
def test_centre_to_centre_times_equal_stencil_bound_and_never_beat_oracle(stencil, ratio):
    w = ratio * V * np.array([np.cos(0.7), np.sin(0.7)])
    g = _graph(stencil, w)
    src = np.array([505.0, 505.0])  # a cell centre
    targets = np.floor(_ring(38, 48, centre=src) / CELL) * CELL + CELL / 2  # snapped to centres
    t = times_from(g, target_fields(g, targets), src[None])[0]
    oracle = np.array([oracle_time(p - src, w, V) for p in targets])
    gauge = stencil_gauge((targets - src) / CELL, w, V, offsets(stencil)) * CELL
    assert np.all(np.isfinite(t))
    assert np.all(t >= oracle * (1 - 1e-9))
    # Farey stencils: the graph achieves the continuous stencil bound exactly at centres.
    np.testing.assert_allclose(t, gauge, rtol=1e-9)
    if ratio == 0.54:
        assert np.max(t / oracle) - 1 <= WORST_AT_054[stencil]


@pytest.mark.parametrize("stencil", [8, 16, 32])
def test_worst_case_error_at_054_matches_the_issue(stencil):
    # Worst over current orientation (by symmetry, 0..45 degrees) and course, of the stencil
    # bound the graph attains exactly (previous test): the issue's figures, from below.
    ang = np.linspace(0, 2 * np.pi, 1440, endpoint=False)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    worst = 0.0
    for phi in np.linspace(0, np.pi / 4, 31):
        w = 0.54 * V * np.array([np.cos(phi), np.sin(phi)])
        o = np.array([oracle_time(u, w, V) for u in d])
        worst = max(worst, float(np.max(stencil_gauge(d, w, V, offsets(stencil)) / o)) - 1)
    assert worst <= WORST_AT_054[stencil]
    assert abs(worst - ISSUE_AT_054[stencil]) <= 0.002


@pytest.mark.parametrize("stencil", [8, 32])
def test_off_centre_points_stay_within_snapping_of_the_oracle(stencil):
    w = 0.6 * V * np.array([np.cos(-2.0), np.sin(-2.0)])
    g = _graph(stencil, w)
    rng = np.random.default_rng(7)
    src = np.array([503.3, 497.1])
    targets = _ring(35, 40, centre=src) + rng.uniform(-4, 4, (40, 2))
    t = times_from(g, target_fields(g, targets), src[None])[0]
    oracle = np.array([oracle_time(p - src, w, V) for p in targets])
    gauge = stencil_gauge((targets - src) / CELL, w, V, offsets(stencil)) * CELL
    # Every leg is a chain of exact straight moves in a uniform current: never below the optimum.
    assert np.all(t >= oracle * (1 - 1e-9))
    # Above the stencil bound by at most the two joins (each under one cell diagonal).
    snap = 2 * CELL * np.sqrt(2) / (V - np.linalg.norm(w))
    assert np.all(t <= gauge + snap)


def test_strong_uniform_current_upstream_unreachable_downstream_matches_oracle():
    w = np.array([1.5, 0.0])
    g = _graph(16, w)
    src = np.array([305.0, 505.0])
    targets = np.array([[705.0, 505.0], [705.0, 605.0], [105.0, 505.0], [305.0, 905.0]])
    t = times_from(g, target_fields(g, targets), src[None])[0]
    assert np.isinf(t[2]) and np.isinf(t[3])  # upstream; straight across (90 deg > 41.8 deg)
    assert np.isfinite(t[0]) and np.isfinite(t[1])
    for k in (0, 1):
        o = oracle_time(targets[k] - src, w, V)
        assert o * (1 - 1e-9) <= t[k] <= o * 1.1
    np.testing.assert_allclose(t[0], 400 / 2.5)
