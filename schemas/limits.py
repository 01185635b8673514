"""Every size limit of the wire contract, as named constants.

They are enforced by the pydantic models (so the OpenAPI document shows them) and, for the
body size, by the service before any parsing.
"""

MAX_CELLS = 1_000_000
"""Grid cells over the region: ceil(width / cell_size) * ceil(height / cell_size)."""
MAX_FIELD_ENTRIES = 60_000_000
"""cells * targets * distinct vehicle speeds: the time-to-go fields a job holds (12 bytes
each, so about 720 MB at the limit)."""
MAX_TARGETS = 500
MAX_VEHICLES = 100
MAX_OBSTACLES = 500
MAX_POLYGON_VERTICES = 1_000
MAX_POLYGON_ROW_CROSSINGS = 20_000_000
"""Sum over every polygon edge of (|dy| / cell_size + 1): the (edge, cell row) pairs the
rasteriser visits, which is what its time grows with (about 0.25 s per million on one core,
so about 5 s at the limit). 500 polygons of 1,000 vertices fit on a 1,000 x 1,000 grid when
each spans a few dozen rows, not when every edge crosses the whole region."""
MAX_FIELD_NODES_PER_AXIS = 1_000
"""Side of a `grid` current field (u and v are at most this many rows and columns)."""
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
