import numpy as np
import pytest
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning import GridField, LinearField, UniformField

from .helpers import PAPER_GRADIENT


def test_uniform_is_constant():
    f = UniformField((0.3, -0.1))
    out = f.sample(np.array([[0.0, 0.0], [500.0, 12.0]]))
    np.testing.assert_array_equal(out, [[0.3, -0.1], [0.3, -0.1]])


def test_linear_matches_paper_formula():
    f = LinearField(PAPER_GRADIENT)
    xy = np.array([[100.0, 200.0], [1000.0, 0.0]])
    expected = 1e-3 * np.array([[0.3 * 100 + 0.2 * 200, -0.2 * 100 + 0.3 * 200], [300.0, -200.0]])
    np.testing.assert_allclose(f.sample(xy), expected, rtol=1e-12)


def test_linear_offset_is_added():
    f = LinearField(((0, 0), (0, 0)), (1.0, 2.0))
    np.testing.assert_array_equal(f.sample(np.zeros((1, 2))), [[1.0, 2.0]])


def test_grid_bilinear_reproduces_bilinear_functions():
    # u = 1 + 2x + 3y + 0.5xy is bilinear, so interpolation must be exact, not just close.
    xs = 10 + 5 * np.arange(4)
    ys = -5 + 5 * np.arange(3)
    X, Y = np.meshgrid(xs, ys)
    f = GridField((10, -5), 5.0, 1 + 2 * X + 3 * Y + 0.5 * X * Y, -X)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(10, 25, 50), rng.uniform(-5, 5, 50)])
    out = f.sample(pts)
    x, y = pts.T
    np.testing.assert_allclose(out[:, 0], 1 + 2 * x + 3 * y + 0.5 * x * y, rtol=1e-12)
    np.testing.assert_allclose(out[:, 1], -x, rtol=1e-12)


def test_grid_index_order_is_u_j_i():
    u = np.array([[0.0, 1.0], [10.0, 11.0]])  # u[j][i]: +1 per step in x, +10 per step in y
    f = GridField((0, 0), 1.0, u, np.zeros((2, 2)))
    np.testing.assert_allclose(f.sample(np.array([[1.0, 0.0], [0.0, 1.0]]))[:, 0], [1.0, 10.0])


def test_grid_outside_is_an_error_not_zero():
    f = GridField((0, 0), 1.0, np.ones((2, 2)), np.ones((2, 2)))
    np.testing.assert_allclose(f.sample(np.array([[1.0, 1.0]])), [[1.0, 1.0]])
    with pytest.raises(PlanningError) as err:
        f.sample(np.array([[0.5, 0.5], [1.5, 0.5]]))
    assert err.value.path == ("field",)
    assert "1.5" in err.value.message


def test_grid_equality_and_hash_follow_contents():
    a = GridField((0, 0), 1.0, np.ones((2, 3)), np.zeros((2, 3)))
    b = GridField((0, 0), 1.0, np.ones((2, 3)), np.zeros((2, 3)))
    c = GridField((0, 0), 1.0, 2 * np.ones((2, 3)), np.zeros((2, 3)))
    assert a == b and hash(a) == hash(b)
    assert a != c
    assert {UniformField((1, 2)), UniformField((1.0, 2.0))} == {UniformField((1, 2))}


@pytest.mark.parametrize(
    "make",
    [
        lambda: GridField((0, 0), 0.0, np.ones((2, 2)), np.ones((2, 2))),
        lambda: GridField((0, 0), 1.0, np.ones((1, 2)), np.ones((1, 2))),
        lambda: GridField((0, 0), 1.0, np.ones((2, 2)), np.ones((3, 2))),
        lambda: LinearField(((1, 2, 3), (4, 5, 6))),
        lambda: UniformField((np.nan, 0)),
    ],
)
def test_invalid_fields_raise(make):
    with pytest.raises(PlanningError):
        make()
