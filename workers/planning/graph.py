"""The stencil digraph: one vertex per free cell, one edge per feasible stencil move.

Edge weight = move length / ``v_net`` (eq. 5, larger root) with the current sampled at the
move's midpoint (see ``kinematics.move_times``). For a linear field that is the mean of the
two cells' currents and the mean current along the move, so the weight is second-order
accurate in the cell size, where the start cell's value (the paper's "currents within each
cell are the same") is first-order and biased by the direction of travel; and a move and
its reverse see the same current. There is no edge when eq. (6) fails, when
``v_net <= 0``, or when the straight move touches a blocked or off-raster cell
(closed-square test, so a diagonal move past a blocked corner is refused: no corner
cutting).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from driftfleet.workers.errors import PlanningError
from driftfleet.workers.planning.grid import CellGrid, OnCellGrid, PlanningSpec, rasterise
from driftfleet.workers.planning.kinematics import net_speed
from driftfleet.workers.planning.stencil import offsets, swept_cells
from scipy import sparse


@dataclass(frozen=True, eq=False)
class StencilGraph(OnCellGrid):
    """Weighted digraph of one ``PlanningSpec`` for vehicles of one water ``speed``.

    Attributes
    ----------
    spec : PlanningSpec
    speed : float
        Vehicle speed through the water (m/s).
    grid : CellGrid
        Raster, vertex numbering (``grid.index``, ``grid.ix``, ``grid.iy``) and centres.
    csr : scipy.sparse.csr_matrix, shape (n_free, n_free)
        Forward weights: ``csr[a, b]`` is the time (s) of the move from cell ``a`` to ``b``.
    reverse_csr : scipy.sparse.csr_matrix
        ``csr.T`` in CSR form, for the time-to-go runs from targets.
    """

    spec: PlanningSpec
    speed: float
    grid: CellGrid
    csr: sparse.csr_matrix
    reverse_csr: sparse.csr_matrix = field(repr=False)

    def cell(self, vertex: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell coordinates ``(ix, iy)`` of vertices."""
        return self.grid.ix[vertex], self.grid.iy[vertex]

    def edge_times(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weights of edges ``a[i] -> b[i]`` (``inf`` where there is no edge)."""
        a = np.asarray(a, dtype=np.intp)
        b = np.asarray(b, dtype=np.intp)
        out = np.full(a.shape, np.inf)
        indptr, indices, data = self.csr.indptr, self.csr.indices, self.csr.data
        for i, (u, w) in enumerate(zip(a.tolist(), b.tolist(), strict=True)):
            row = indices[indptr[u] : indptr[u + 1]]
            hit = np.flatnonzero(row == w)
            if hit.size:
                out[i] = data[indptr[u] + hit[0]]
        return out


def _move_masks(grid: CellGrid, stencil: int) -> list[np.ndarray]:
    """Per stencil move, the ``(ny, nx)`` mask of cells it may start from geometrically.

    Vectorised over cells with a padded free mask: a move is allowed from every cell where
    all the cells it sweeps are free, computed as an AND of shifted copies of the mask.
    """
    ny, nx = grid.shape
    pad = 3
    free = np.zeros((ny + 2 * pad, nx + 2 * pad), dtype=bool)
    free[pad : pad + ny, pad : pad + nx] = ~grid.blocked
    masks = []
    for swept in swept_cells(stencil):
        ok = np.ones((ny, nx), dtype=bool)
        for cx, cy in swept:
            ok &= free[pad + cy : pad + cy + ny, pad + cx : pad + cx + nx]
        masks.append(ok)
    return masks


def _rows_to_csr(
    rows: np.ndarray, cols: np.ndarray, weights: np.ndarray, n: int
) -> sparse.csr_matrix:
    """CSR from edges given as runs that are each sorted by row (one run per stencil move).

    A stable argsort merges the runs (timsort sees them as pre-sorted runs), which is several
    times faster than scipy's COO conversion, whose duplicate check sorts every row again.
    Indices within a row stay in the stencil's angular order (unsorted), which csgraph
    accepts.
    """
    order = np.argsort(rows, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    return sparse.csr_matrix(
        (weights[order], cols[order].astype(np.int32, copy=False), indptr), shape=(n, n)
    )


def build_graph(spec: PlanningSpec, speed: float) -> StencilGraph:
    """Rasterise ``spec`` and weight every feasible stencil move for water speed ``speed``.

    Parameters
    ----------
    spec : PlanningSpec
    speed : float
        Vehicle speed through the water, > 0.

    Returns
    -------
    StencilGraph

    Raises
    ------
    PlanningError
        If ``speed`` is not positive (path ``("vehicles",)``), the raster exceeds
        ``MAX_CELLS`` (path ``("grid", "cell_size")``), or a ``GridField`` does not cover a
        move (path ``("field",)``).

    Examples
    --------
    >>> from driftfleet.workers.planning import PlanningSpec, Region, UniformField
    >>> spec = PlanningSpec(Region(0, 0, 100, 100), 10.0, 8, UniformField((0.1, 0.0)))
    >>> build_graph(spec, 1.0).n_free
    100
    """
    speed = float(speed)
    if not np.isfinite(speed) or speed <= 0:
        raise PlanningError(f"vehicle speed must be positive, got {speed}", ("vehicles",))
    grid = rasterise(spec)
    moves = offsets(spec.stencil)
    cell = grid.cell
    rows, cols, weights = [], [], []
    for (dx, dy), ok in zip(moves, _move_masks(grid, spec.stencil), strict=True):
        iy, ix = np.nonzero(ok)  # row-major, so the sources come out in vertex order
        if iy.size == 0:
            continue
        a = grid.index[iy, ix]
        # Every move of one stencil direction has the same length and unit vector, so only
        # the current varies: sample it at the midpoints and solve eq. (5) in one pass.
        step = np.array([dx, dy], dtype=float)
        length = float(np.hypot(dx, dy)) * cell
        mid = grid.centres[a] + 0.5 * cell * step
        unit = np.broadcast_to(step * (cell / length), mid.shape)
        vnet = net_speed(spec.field.sample(mid), unit, speed)
        feasible = vnet > 0.0
        rows.append(a[feasible])
        cols.append(grid.index[iy[feasible] + dy, ix[feasible] + dx])
        weights.append(length / vnet[feasible])
    n = grid.n_free
    if rows:
        csr = _rows_to_csr(np.concatenate(rows), np.concatenate(cols), np.concatenate(weights), n)
    else:
        csr = sparse.csr_matrix((n, n))
    reverse = csr.T.tocsr()
    for m in (csr, reverse):
        m.indices = m.indices.astype(np.int32, copy=False)
        m.indptr = m.indptr.astype(np.int32, copy=False)
    return StencilGraph(spec, speed, grid, csr, reverse)


def graph_arrays(graph: StencilGraph) -> dict[str, np.ndarray]:
    """The graph as plain arrays, for storing it (its spec and speed are the caller's key,
    so they are not included); `graph_from_arrays` is the inverse."""
    g, csr = graph.grid, graph.csr
    return {
        "origin": np.asarray(g.origin, dtype=float),
        "cell": np.asarray([g.cell], dtype=float),
        "blocked": g.blocked,
        "index": g.index,
        "ix": g.ix,
        "iy": g.iy,
        "centres": g.centres,
        "data": csr.data,
        "indices": csr.indices,
        "indptr": csr.indptr,
    }


def graph_from_arrays(a: dict[str, np.ndarray], spec: PlanningSpec, speed: float) -> StencilGraph:
    """Inverse of `graph_arrays` for the ``spec`` and ``speed`` the arrays were stored under."""
    grid = CellGrid(
        origin=(float(a["origin"][0]), float(a["origin"][1])),
        cell=float(a["cell"][0]),
        blocked=a["blocked"],
        index=a["index"],
        ix=a["ix"],
        iy=a["iy"],
        centres=a["centres"],
    )
    n = len(a["ix"])
    csr = sparse.csr_matrix((a["data"], a["indices"], a["indptr"]), shape=(n, n))
    return StencilGraph(spec=spec, speed=speed, grid=grid, csr=csr, reverse_csr=csr.T.tocsr())
