import numpy as np
import pytest
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning import (
    MAX_CELLS,
    PlanningSpec,
    Polygon,
    Rectangle,
    Region,
    UniformField,
    build_graph,
    check_positions,
    rasterise,
)

from .helpers import paper_spec

L_SHAPE = Polygon(((0, 0), (40, 0), (40, 10), (10, 10), (10, 40), (0, 40)))


def test_rectangle_is_closed():
    r = Rectangle((150, 300), (100, 120))
    pts = np.array([[150, 100], [225, 110], [300, 120], [149.9, 110], [200, 120.1]])
    assert r.contains(pts).tolist() == [True, True, True, False, False]


def test_concave_polygon_containment():
    pts = np.array([[5, 5], [35, 5], [5, 35], [25, 25], [40, 5], [10, 20], [-1, 5]])
    assert L_SHAPE.contains(pts).tolist() == [True, True, True, False, True, True, False]


def test_paper_obstacles_block_cells_by_centre():
    grid = rasterise(paper_spec(10.0))
    assert grid.shape == (100, 100)
    # [150, 300] x [100, 120] covers centres x = 155..295 (15 columns), y = 105, 115 (2 rows).
    # [400, 420] x [350, 500]: 2 x 15; [600, 750] x [600, 620]: 15 x 2.
    assert grid.blocked.sum() == 3 * 30
    assert grid.blocked[10, 15] and grid.blocked[11, 29] and not grid.blocked[12, 15]
    assert not grid.blocked[10, 14] and not grid.blocked[10, 30]
    assert grid.n_free == 10_000 - 90


def test_polygon_cells_blocked_by_centre():
    spec = PlanningSpec(Region(0, 0, 50, 50), 10.0, 8, UniformField((0, 0)), (L_SHAPE,))
    grid = rasterise(spec)
    # Centres (5, 5), (15, 5), (25, 5), (35, 5), (5, 15), (5, 25), (5, 35) are inside.
    assert grid.blocked.sum() == 7
    assert grid.blocked[0, :4].all() and grid.blocked[:4, 0].all() and not grid.blocked[1, 1]


def test_overhanging_cells_outside_region_are_blocked():
    spec = PlanningSpec(Region(0, 0, 25, 10), 10.0, 8, UniformField((0, 0)))
    grid = rasterise(spec)
    assert grid.shape == (1, 3)
    assert grid.blocked.tolist() == [[False, False, False]]  # centre x = 25 on the edge: in
    spec = PlanningSpec(Region(0, 0, 24, 10), 10.0, 8, UniformField((0, 0)))
    assert rasterise(spec).blocked.tolist() == [[False, False, True]]


@pytest.mark.parametrize(
    ("point", "words"),
    [
        ((-1.0, 50.0), "outside the region"),
        ((50.0, 1000.5), "outside the region"),
        ((200.0, 110.0), "inside an obstacle"),
        ((410.0, 350.0), "inside an obstacle"),  # on the boundary: obstacles are closed
    ],
)
def test_check_positions_names_the_culprit(point, words):
    with pytest.raises(PlanningError) as err:
        check_positions(paper_spec(10.0), np.array([[10.0, 10.0], point]), ["T1", "T2"], "targets")
    assert err.value.path == ("targets", 1, "position")
    assert "T2" in err.value.message and words in err.value.message


def test_point_in_open_water_of_a_blocked_cell_is_refused():
    # Cell [400, 410] x [390, 400] has its centre (405, 395) in the obstacle; (401, 395) not.
    spec = PlanningSpec(
        Region(0, 0, 1000, 1000),
        10.0,
        8,
        UniformField((0, 0)),
        (Rectangle((402, 420), (350, 500)),),
    )
    with pytest.raises(PlanningError) as err:
        check_positions(spec, np.array([[401.0, 395.0]]), ["V7"], "vehicles")
    assert err.value.path == ("vehicles", 0, "position")
    assert "V7" in err.value.message and "blocked" in err.value.message


def test_check_positions_accepts_free_points_and_uses_kind():
    spec = paper_spec(10.0)
    check_positions(
        spec, np.array([[0.0, 0.0], [1000.0, 1000.0], [500.0, 500.0]]), "abc", "vehicles"
    )
    with pytest.raises(PlanningError) as err:
        check_positions(spec, np.array([[np.nan, 0.0]]), ["V9"], "vehicles")
    assert err.value.path == ("vehicles", 0, "position") and "V9" in err.value.message


def test_too_many_cells_is_refused_before_allocating():
    spec = PlanningSpec(Region(0, 0, 1000, 1000), 0.999, 8, UniformField((0, 0)))
    assert spec.shape[0] * spec.shape[1] > MAX_CELLS
    with pytest.raises(PlanningError) as err:
        build_graph(spec, 1.0)
    assert err.value.path == ("grid", "cell_size")


def test_spec_validates_itself():
    with pytest.raises(PlanningError) as err:
        PlanningSpec(Region(0, 0, 10, 10), 1.0, 12, UniformField((0, 0)))
    assert err.value.path == ("grid", "stencil")
    with pytest.raises(PlanningError):
        Region(0, 0, 0, 10)
    with pytest.raises(PlanningError):
        build_graph(PlanningSpec(Region(0, 0, 10, 10), 1.0, 8, UniformField((0, 0))), 0.0)
