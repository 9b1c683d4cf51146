"""The store file's format: its version and application id, SQLite settings, the schema of
format version 2 (see the package docstring) and the columns of a primitive row."""

from __future__ import annotations

#: Version of the file layout described in the module docstring; bump on incompatible change.
#: 2: ids from SQLite, increments, per-vertex priors, per-cell CPD counts, CRCs, WAL. Fields
#: added to a primitive record since (``chosen_under``) live in its ``extra`` JSON: additive, so
#: version-2 files written before them open unchanged and read the field as absent.
FORMAT_VERSION: int = 2

#: ``PRAGMA application_id`` of an AHMP store: the ASCII bytes "AHMP" as a big-endian int32.
APPLICATION_ID = 0x41484D50

#: Seconds a connection waits for another process's write lock before failing (SQLite busy
#: timeout). Long enough for another planner process to save a 30k-milestone roadmap (~1 s).
BUSY_TIMEOUT_S = 30.0

#: ``PRAGMA synchronous`` level; NORMAL is crash safe with WAL (see the module docstring).
#: Measured on the development VM's disk: a small commit takes 0.37 ms with NORMAL, 3.2 ms with
#: FULL (one fsync), against 0.3 ms for a cache hit inside the planner.
SYNCHRONOUS = "NORMAL"

#: Advice appended to every damage message.
REBUILD_ADVICE = "delete it (or move it away) and rebuild it with `ahmp roadmap build --store {path}`"

_SCHEMA = """
CREATE TABLE info (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE roadmap_array (
    name TEXT PRIMARY KEY, dtype TEXT NOT NULL, shape TEXT NOT NULL, crc INTEGER NOT NULL,
    data BLOB NOT NULL
);
CREATE TABLE hms (
    id INTEGER PRIMARY KEY CHECK (id = 0), dim INTEGER NOT NULL, alpha REAL
);
CREATE TABLE hms_primitive (
    pid INTEGER PRIMARY KEY AUTOINCREMENT,
    waypoints BLOB NOT NULL, vertex_ids BLOB NOT NULL, crc INTEGER NOT NULL,
    world_version INTEGER NOT NULL, created REAL,
    length REAL, energy REAL, duration REAL, min_clearance REAL,
    uses INTEGER NOT NULL, successes INTEGER NOT NULL, failures INTEGER NOT NULL,
    extra TEXT NOT NULL
);
CREATE TABLE hms_node (
    pid INTEGER NOT NULL, vertex INTEGER NOT NULL, PRIMARY KEY (pid, vertex)
) WITHOUT ROWID;
CREATE INDEX hms_node_vertex ON hms_node(vertex);
CREATE TABLE hms_weight (vertex INTEGER PRIMARY KEY, weight REAL NOT NULL);
CREATE TABLE belief (
    id INTEGER PRIMARY KEY CHECK (id = 0), prior TEXT NOT NULL, num_outcomes INTEGER NOT NULL
);
CREATE TABLE belief_count (
    node TEXT NOT NULL, cell INTEGER NOT NULL, count REAL NOT NULL, PRIMARY KEY (node, cell)
) WITHOUT ROWID;
CREATE TABLE outcome (
    id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL NOT NULL, record TEXT NOT NULL
);
"""

_TABLES = frozenset({
    "info", "meta", "roadmap_array", "hms", "hms_primitive", "hms_node", "hms_weight", "belief",
    "belief_count", "outcome",
})

#: Float and int columns of ``hms_primitive`` besides the arrays (SQLite REAL keeps +-inf; NaN
#: becomes NULL and is read back as NaN).
_PRIM_FLOATS = ("created", "length", "energy", "duration", "min_clearance")
_PRIM_INTS = ("world_version", "uses", "successes", "failures")
_PRIM_SCALARS = ("world_version", *_PRIM_FLOATS)
_PRIM_COLUMNS = ("pid", "waypoints", "vertex_ids", "crc", *_PRIM_INTS, *_PRIM_FLOATS, "extra")
_PRIM_HEAD = ("pid", *_PRIM_INTS, *_PRIM_FLOATS, "extra")
_PRIM_KNOWN = frozenset(_PRIM_COLUMNS) - {"extra", "crc"}
