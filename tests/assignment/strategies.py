"""Hypothesis strategies: small random drift-field instances."""

from __future__ import annotations

from hypothesis import strategies as st

from tests.assignment.instances import max_current, random_problem


@st.composite
def problems(draw, max_targets: int = 7, max_vehicles: int = 3, symmetric: bool = False):
    m = draw(st.integers(1, max_vehicles))
    speeds = draw(st.sampled_from([(1.0,), (1.0, 1.5), (0.8, 1.0, 2.0)]))
    # Only currents every vehicle can beat, so that every leg is finite and every algorithm
    # must find a feasible solution (infinite legs are tested on purpose elsewhere).
    drifts = [d for d in (0.5, 1.0, 1.8) if max_current(d) < min(speeds)]
    return random_problem(
        n=draw(st.integers(0, max_targets)),
        m=m,
        n_caps=draw(st.integers(1, min(m, 2))),
        seed=draw(st.integers(0, 2**31 - 1)),
        symmetric=symmetric,
        drift=0.0 if symmetric else draw(st.sampled_from(drifts)),
        speeds=speeds,
    )
