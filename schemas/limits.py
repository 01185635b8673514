"""Every size limit of the wire contract, as named constants.

They are enforced by the pydantic models (so the OpenAPI document shows them) and, for the
body size, by the service before any parsing. The size limits bound a job's *time*, not its
memory: a job keeps only the matrix entries and plans the fields of the few legs it uses
again, so its memory grows with the cells of one chunk of fields, not with cells x targets x
speeds (see README, "Scale").
"""

MAX_CELLS = 1_000_000
"""Grid cells over the region: ceil(width / cell_size) * ceil(height / cell_size). Each
target and distinct speed costs one Dijkstra run over these cells (about a second at the
limit), so together with MAX_TARGETS this bounds a job's planning time."""
MAX_TARGETS = 500
"""Targets per job: Dijkstra runs per speed, and the auction's size."""
MAX_VEHICLES = 100
MAX_OBSTACLES = 500
MAX_POLYGON_VERTICES = 1_000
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
