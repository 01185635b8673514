import numpy as np
from driftfleet.workers.planning import heading, move_times, net_speed
from driftfleet.workers.planning.fields import UniformField


def _unit(angle):
    return np.column_stack([np.cos(angle), np.sin(angle)])


def test_net_speed_solves_eq1_with_the_larger_root():
    rng = np.random.default_rng(0)
    w = rng.normal(size=(200, 2)) * 0.7
    d = _unit(rng.uniform(0, 2 * np.pi, 200))
    vnet = net_speed(w, d, 1.0)
    ok = vnet > 0
    assert ok.sum() > 150
    # Eq. (1): the water velocity vnet d - w has magnitude v.
    water = vnet[ok, None] * d[ok] - w[ok]
    np.testing.assert_allclose(np.hypot(*water.T), 1.0, rtol=1e-12)
    # Larger root: the other root of eq. (5) is 2 (w.d) - vnet, never larger.
    other = 2 * np.einsum("ij,ij->i", w[ok], d[ok]) - vnet[ok]
    assert np.all(other <= vnet[ok] + 1e-12)


def test_eq6_infeasible_crosscurrent_gives_zero():
    w = np.array([[2.0, 0.0]])
    # Due north across a 2 m/s current at v = 1: |sin(90 deg)| = 1 > v / v_c = 0.5.
    assert net_speed(w, _unit(np.array([np.pi / 2])), 1.0)[0] == 0.0
    # 20 degrees off the current: |sin| = 0.34 <= 0.5, feasible, both roots positive.
    assert net_speed(w, _unit(np.array([np.deg2rad(20)])), 1.0)[0] > 2.0


def test_upstream_against_strong_current_is_infeasible():
    # Eq. (6) holds (sin = 0) but both roots are negative: v_net <= 0.
    assert net_speed(np.array([[-1.5, 0.0]]), _unit(np.array([0.0])), 1.0)[0] == 0.0


def test_heading_compensates_crosscurrent():
    # Current pushes north at 0.5; to make good due east, steer 30 degrees south of east.
    psi = heading(np.array([[0.0, 0.5]]), _unit(np.array([0.0])), 1.0)
    np.testing.assert_allclose(psi, [-np.pi / 6], atol=1e-12)
    assert np.isnan(heading(np.array([[0.0, 2.0]]), _unit(np.array([0.0])), 1.0)[0])


def test_move_times_zero_length_and_infeasible():
    f = UniformField((3.0, 0.0))
    t = move_times(np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [-10.0, 0.0]]), f, 1.0)
    assert t[0] == 0.0 and np.isinf(t[1])
    t = move_times(np.array([[0.0, 0.0]]), np.array([[40.0, 0.0]]), f, 1.0)
    np.testing.assert_allclose(t, [10.0])
