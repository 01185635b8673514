"""The planning region, its raster of square cells, and position checks.

Cell ``(ix, iy)`` is the square ``[x_min + ix*l, x_min + (ix+1)*l] x [y_min + iy*l, ...]``.
A cell is *blocked* when its centre lies in an obstacle (the issue's rule) or outside the
region (the last row/column can overhang when the size does not divide the region).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from driftfleet.workers.errors import PlanningError, point
from driftfleet.workers.planning.fields import Field
from driftfleet.workers.planning.obstacles import Obstacle, blocked_cells, inside_any
from driftfleet.workers.planning.stencil import STENCILS

from driftfleet.limits import MAX_CELLS, grid_shape

#: ``PlanningSpec.planner`` values; the first is the default (see ``planner``).
PLANNERS = ("anyangle", "stencil")


@dataclass(frozen=True)
class Region:
    """The rectangle of operation, metres in the local east/north frame."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def __post_init__(self) -> None:
        vals = (self.x_min, self.y_min, self.x_max, self.y_max)
        if not all(np.isfinite(vals)) or self.x_max <= self.x_min or self.y_max <= self.y_min:
            raise PlanningError(f"empty or non-finite region {vals}", ("region",))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Mask of the ``(k, 2)`` points inside the closed region."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        return (
            (p[:, 0] >= self.x_min)
            & (p[:, 0] <= self.x_max)
            & (p[:, 1] >= self.y_min)
            & (p[:, 1] <= self.y_max)
        )


@dataclass(frozen=True)
class PlanningSpec:
    """Everything the planner needs about the world (not about vehicles or targets)."""

    region: Region
    cell_size: float
    stencil: int
    field: Field
    obstacles: tuple[Obstacle, ...] = ()
    planner: str = PLANNERS[0]

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise PlanningError(f"planner must be one of {PLANNERS}", ("grid", "planner"))
        if not np.isfinite(self.cell_size) or self.cell_size <= 0:
            raise PlanningError("cell_size must be positive", ("grid", "cell_size"))
        if self.stencil not in STENCILS:
            raise PlanningError(f"stencil must be one of {STENCILS}", ("grid", "stencil"))
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    @property
    def shape(self) -> tuple[int, int]:
        """Raster size ``(ny, nx)``."""
        r = self.region
        return grid_shape(r.x_max - r.x_min, r.y_max - r.y_min, self.cell_size)


@dataclass(frozen=True, eq=False)
class CellGrid:
    """The rasterised region: which cells are free and how they are numbered.

    Attributes
    ----------
    origin : tuple of float
        Lower-left corner of cell ``(0, 0)``.
    cell : float
        Cell size.
    blocked : ndarray of bool, shape (ny, nx)
    index : ndarray of int32, shape (ny, nx)
        Vertex number of each free cell, -1 for blocked cells.
    ix, iy : ndarray of intp, shape (n_free,)
        Cell coordinates of each vertex.
    centres : ndarray, shape (n_free, 2)
    """

    origin: tuple[float, float]
    cell: float
    blocked: np.ndarray
    index: np.ndarray
    ix: np.ndarray
    iy: np.ndarray
    centres: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        """Raster size ``(ny, nx)``."""
        ny, nx = self.blocked.shape
        return int(ny), int(nx)

    @property
    def n_free(self) -> int:
        """Number of free cells (graph vertices)."""
        return int(self.ix.shape[0])

    def cell_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell coordinates ``(ix, iy)`` containing each point (clamped to the raster, so a
        point on the region's far edge belongs to the last cell)."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        ny, nx = self.shape
        ix = np.clip(np.floor((p[:, 0] - self.origin[0]) / self.cell), 0, nx - 1)
        iy = np.clip(np.floor((p[:, 1] - self.origin[1]) / self.cell), 0, ny - 1)
        return ix.astype(np.intp), iy.astype(np.intp)

    def vertex_of(self, xy: np.ndarray) -> np.ndarray:
        """Vertex number of each point's cell (-1 if that cell is blocked)."""
        ix, iy = self.cell_of(xy)
        return self.index[iy, ix]

    def lookup(self, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
        """Vertex numbers of cells ``(ix, iy)``; -1 for blocked or off-raster cells."""
        ny, nx = self.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.full(np.shape(ix), -1, dtype=np.int32)
        out[inside] = self.index[iy[inside], ix[inside]]
        return out


class OnCellGrid:
    """What either planner answers about its raster ``grid`` (vertices = free cells)."""

    grid: CellGrid

    @property
    def n_free(self) -> int:
        """Number of vertices (free cells)."""
        return self.grid.n_free

    @property
    def centres(self) -> np.ndarray:
        """Centres of the free cells, shape ``(n_free, 2)``, in vertex order."""
        return self.grid.centres

    def vertex_of(self, xy: np.ndarray) -> np.ndarray:
        """Vertex of the cell containing each point (-1 if blocked)."""
        return self.grid.vertex_of(xy)


def rasterise(spec: PlanningSpec) -> CellGrid:
    """Build the ``CellGrid`` of ``spec``.

    Raises
    ------
    PlanningError
        If the raster would exceed ``MAX_CELLS`` (path ``("grid", "cell_size")``).
    """
    ny, nx = spec.shape
    if nx * ny > MAX_CELLS:
        raise PlanningError(
            f"cell_size {spec.cell_size:g} gives {nx} x {ny} = {nx * ny} cells, more than "
            f"the limit of {MAX_CELLS}",
            ("grid", "cell_size"),
        )
    origin = (float(spec.region.x_min), float(spec.region.y_min))
    # Cell centres by column and by row: a raster test then runs row by row (see
    # `obstacles.blocked_cells`) instead of point by point.
    xs = origin[0] + (np.arange(nx) + 0.5) * spec.cell_size
    ys = origin[1] + (np.arange(ny) + 0.5) * spec.cell_size
    r = spec.region
    in_region = ((ys >= r.y_min) & (ys <= r.y_max))[:, None] & ((xs >= r.x_min) & (xs <= r.x_max))[
        None, :
    ]
    blocked = ~in_region | blocked_cells(spec.obstacles, xs, ys)
    index = np.full((ny, nx), -1, dtype=np.int32)
    free_iy, free_ix = np.nonzero(~blocked)
    index[free_iy, free_ix] = np.arange(free_ix.shape[0], dtype=np.int32)
    for arr in (blocked, index, free_ix, free_iy):
        arr.setflags(write=False)
    free_centres = np.stack([xs[free_ix], ys[free_iy]], axis=1)
    free_centres.setflags(write=False)
    return CellGrid(origin, float(spec.cell_size), blocked, index, free_ix, free_iy, free_centres)


def check_positions(
    spec: PlanningSpec,
    points: np.ndarray,
    ids: Sequence[str],
    kind: str,
    grid: CellGrid | None = None,
) -> None:
    """Raise if any point cannot be planned from or to.

    A point is rejected when it lies outside the region, inside an obstacle by the *exact*
    geometry, or in a cell the raster blocks (its centre is in an obstacle): the first would
    be meaningless, the second a collision, the third unplannable on the graph even though
    the point itself is in open water.

    Parameters
    ----------
    spec : PlanningSpec
    points : ndarray, shape (k, 2)
    ids : sequence of str
        Names used in messages (target or vehicle ids).
    kind : {"targets", "vehicles"}
        First element of the error path.
    grid : CellGrid, optional
        Reuse an existing raster instead of building one.

    Raises
    ------
    PlanningError
        With path ``(kind, index, "position")`` for the first offending point.
    """
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    noun = "target" if kind == "targets" else "vehicle" if kind == "vehicles" else kind
    finite = np.all(np.isfinite(p), axis=1)
    outside = ~finite | ~spec.region.contains(np.where(finite[:, None], p, 0.0))
    for i in np.flatnonzero(outside)[:1]:
        raise PlanningError(
            f"{noun} {ids[i]!r} at {point(p[i])} is outside the region",
            (kind, int(i), "position"),
        )
    in_obstacle = inside_any(spec.obstacles, p)
    for i in np.flatnonzero(in_obstacle)[:1]:
        raise PlanningError(
            f"{noun} {ids[i]!r} at {point(p[i])} is inside an obstacle",
            (kind, int(i), "position"),
        )
    grid = grid if grid is not None else rasterise(spec)
    in_blocked = grid.vertex_of(p) < 0
    for i in np.flatnonzero(in_blocked)[:1]:
        raise PlanningError(
            f"{noun} {ids[i]!r} at {point(p[i])} lies in a grid cell blocked by an "
            f"obstacle (cell size {spec.cell_size:g}); move it or use smaller cells",
            (kind, int(i), "position"),
        )


def same_water(grid: CellGrid, point: np.ndarray, others: np.ndarray) -> bool:
    """Whether ``point`` and any of ``others`` (k, 2) lie in one connected body of free
    cells (edge-adjacent: moves never squeeze between two cells that only share a corner),
    i.e. whether obstacles alone could be what separates them."""
    from scipy import ndimage

    labels, _ = ndimage.label(~grid.blocked)
    ix, iy = grid.cell_of(np.asarray(point, dtype=float).reshape(1, 2))
    ox, oy = grid.cell_of(np.asarray(others, dtype=float).reshape(-1, 2))
    here = labels[iy[0], ix[0]]
    return bool(here > 0 and np.any(labels[oy, ox] == here))
