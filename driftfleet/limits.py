"""Every size limit of the wire contract, as named constants, and the grid's cell count.

They are enforced by the pydantic models (so the OpenAPI document shows them) and, for the
body size, by the service before any parsing. The size limits bound a job's *time*, not its
memory: a job keeps only the matrix entries and plans the fields of the few legs it uses
again, so its memory grows with the cells of one chunk of fields, not with cells x targets x
speeds (see docs/architecture.md, "Scale"). This module imports nothing, so the pure planning
package and the schemas share it (one formula for the number of cells).
"""

import sys
from math import ceil, isfinite

MAX_CELLS = 1_000_000
"""Grid cells over the region: ``grid_shape(...)``'s ny * nx. Each target and distinct speed
costs one field over these cells (about a second at the limit), so together with MAX_TARGETS
this bounds a job's planning time."""


MAX_TARGETS = 500
"""Targets per job: field searches per speed, and the auction's size."""
MAX_VEHICLES = 100
MAX_OBSTACLES = 500
MAX_POLYGON_VERTICES = 1_000
MAX_POLYGON_ROW_CROSSINGS = 20_000_000
"""Sum over every polygon edge of (|dy| / cell_size + 1): the (edge, cell row) pairs the
rasteriser visits, which is what its time grows with (about 0.25 s per million on one core,
so about 5 s at the limit). 500 polygons of 1,000 vertices fit on a 1,000 x 1,000 grid when
each spans a few dozen rows, not when every edge crosses the whole region."""
MAX_POLYGON_RINGS = 100
"""Rings of a GeoJSON Polygon (exterior plus holes), and polygons of a MultiPolygon."""
DEFAULT_MAX_DATASET_BYTES = 64 * 1024 * 1024
"""A current dataset upload (NetCDF file) may be this large (DRIFTFLEET_MAX_DATASET_BYTES)."""
MAX_FIELD_NODES_PER_AXIS = 1_000
"""Side of a `grid` current field (u and v are at most this many rows and columns)."""
MAX_FIELD_TIMES = 1_000
"""Times of a current that changes in time: a field's ``times``, and the time steps a dataset
field with ``"time": "varying"`` reads (hourly data for six weeks)."""
MAX_FIELD_TIME_NODES = 8_000_000
"""Nodes times times of a current that changes in time: a ``grid`` field's rows x columns x
times, and for a dataset read in time the planning cells' corners x the steps read. The
planner holds every frame (u and v in float64: 128 MB at the limit)."""
MAX_DEMANDS_PER_TARGET = 32
MAX_ID_LENGTH = 64
MAX_NAME_LENGTH = 200
MAX_COORDINATE = 1e7
"""Absolute value of any coordinate in metres (a local frame; 10,000 km is plenty)."""
MAX_SPEED = 1e3
MAX_CURRENT = 1e3
MAX_TIME = 1e9
MAX_SEED = 2**32 - 1
MAX_OPTIONS = 16
DEFAULT_MAX_BODY_BYTES = 4 * 1024 * 1024


def cells_along(extent: float, cell_size: float) -> int:
    """Cells needed to cover ``extent`` metres: ceil(extent / cell_size), at least 1.

    A relative slack of 1e-9 keeps exact multiples exact despite floating-point division
    (700 m of 0.7 m cells is 1000 columns, not 1001). A ratio too large for a float (a
    subnormal cell size) counts as more cells than any limit allows."""
    ratio = extent / cell_size
    if not isfinite(ratio):
        return sys.maxsize
    return max(1, ceil(ratio - 1e-9))


def grid_shape(width: float, height: float, cell_size: float) -> tuple[int, int]:
    """The raster ``(ny, nx)`` of a ``width`` x ``height`` region at ``cell_size``."""
    return cells_along(height, cell_size), cells_along(width, cell_size)
