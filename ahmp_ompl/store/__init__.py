"""Experience store: one SQLite file per robot + scene family holding everything AHMP learns.

The file keeps the PRM roadmap arrays (complete or partial, with what is needed to resume its
growth), the Heuristic Motion Space (HMS) of Buchholz et al., "Context-Aware Behavior Learning
with Heuristic Motion Memory for Underwater Manipulation" (IROS 2025, arXiv:2507.14099), the
Bayesian network's CPD counts, free-form metadata, an outcome log and a :class:`Fingerprint` of
the planning problem the experience belongs to (format version, package version, URDF hash,
planning joint names and bounds, motion-validity resolution).

Guarantees:

* **Fingerprinted.** Opening a store with a fingerprint that differs in any compared field raises
  :class:`~ahmp_ompl.errors.FingerprintMismatchError` naming the file and every differing field
  with both values. A different package version only logs a warning. A file of an older format
  version is refused with the advice to rebuild it with ``ahmp roadmap build``.
* **Shared by processes without loss.** Primitive ids come from SQLite (``INTEGER PRIMARY KEY
  AUTOINCREMENT``, assigned at insert by :meth:`ExperienceStore.add_primitive`, never reused).
  Every later change is written as an *increment*: a connection remembers the counters, highway
  weights and CPD counts it last read or wrote and stores the difference
  (``UPDATE ... SET uses = uses + ?``), so the updates of concurrent processes add up instead of
  overwriting each other. Priors are one row per highway vertex, the CPD counts one row per table
  cell. :meth:`ExperienceStore.pull_hms` and ``PRAGMA data_version`` hand a process what the others
  added since it last looked.
* **Transactional and crash safe.** Every write method is one SQLite transaction (``BEGIN
  IMMEDIATE`` ... ``COMMIT``); :meth:`ExperienceStore.transaction` groups several. The journal is
  a write-ahead log (``journal_mode=WAL``): readers never block the writer, and a writer waits up
  to :data:`BUSY_TIMEOUT_S` for another. ``synchronous=NORMAL`` (see :data:`SYNCHRONOUS`): a
  process killed at any moment loses nothing committed (the WAL is in the OS cache) and an
  interrupted transaction leaves the previous state; a power cut can lose the last few commits
  but never corrupts the file. FULL would add one fsync to every query's commit for protection
  against power loss of experience that a later query regenerates. The WAL is folded back into
  the file when the last connection closes, so a closed store is one file again.
* **Damage is detected and named.** Arrays carry a CRC-32 of their bytes; :meth:`ExperienceStore.check`
  runs ``PRAGMA integrity_check`` and verifies every array (checksum, dtype, shape, index ranges,
  CSR consistency, finite vertices), the HMS and the belief; opening runs ``PRAGMA quick_check``.
  Each failure raises :class:`~ahmp_ompl.errors.StoreDamagedError` naming the file and the damage.
* **Self-describing.** ``PRAGMA application_id`` marks the file as an AHMP store and
  ``PRAGMA user_version`` holds :data:`FORMAT_VERSION`; arrays are ``.npy`` bytes
  (``allow_pickle=False``), everything else JSON (``NaN``/``Infinity`` tokens allowed, as Python's
  :mod:`json` writes them).

Schema of format version 2::

    info(key TEXT PRIMARY KEY, value TEXT)       -- JSON: fingerprint, created, updated,
                                                 --       roadmap_meta (complete, max_samples,
                                                 --       n_vertices, resume state, ...)
    meta(key TEXT PRIMARY KEY, value TEXT)       -- JSON: user metadata (set_meta/get_meta)
    roadmap_array(name TEXT PRIMARY KEY, dtype TEXT, shape TEXT, crc INTEGER, data BLOB)
    hms(id = 0, dim INTEGER, alpha REAL)                              -- header
    hms_primitive(pid INTEGER PRIMARY KEY AUTOINCREMENT, waypoints BLOB, vertex_ids BLOB,
                  crc INTEGER, world_version, created, length, energy, duration, min_clearance,
                  uses, successes, failures, extra TEXT)              -- one row per primitive
                  -- extra: JSON of the record's other fields, among them chosen_under (the
                  -- decision contexts the motion was planned under; absent in rows written
                  -- before it: unknown conditions, so the planner plans such a query afresh)
    hms_node(pid, vertex)                        -- which primitive passes which roadmap vertex
    hms_weight(vertex INTEGER PRIMARY KEY, weight REAL)               -- highway prior w(u)
    belief(id = 0, prior TEXT, num_outcomes INTEGER)  -- JSON network at its priors + outcomes
    belief_count(node TEXT, cell INTEGER, count REAL)  -- learned counts added to the prior
    outcome(id INTEGER PRIMARY KEY AUTOINCREMENT, timestamp REAL, record TEXT)

The CPD counts are stored as increments over the priors rather than recomputed from the outcome
log: a log record lacks the path features the network was updated with (duration) and the
options of the network that learned it, and replaying a growing log on every open costs
O(outcomes) where the increments cost O(CPD cells).

The package's modules, bottom first: ``schema`` (format version, SQLite settings, the tables),
``fingerprint``, ``encoding`` (JSON and ``.npy`` cells), ``sqlfile`` (connect, classify, damage
errors, the stored fingerprint), ``connection`` (transactions, checked reads; the base of the
parts), ``roadmap_blobs``, ``hms_records``, ``records`` (network counts, metadata, outcomes) and
``experience`` (the public :class:`ExperienceStore` made of those parts). Import from
``ahmp_ompl.store``; the modules' underscored helpers are private to the package.
"""

from __future__ import annotations

from .experience import ExperienceStore
from .fingerprint import BOUNDS_ATOL, RESOLUTION_RTOL, Fingerprint
from .hms_records import WEIGHT_NOISE_RTOL, HMSPull
from .records import OUTCOME_RESERVED_KEYS
from .schema import (
    APPLICATION_ID,
    BUSY_TIMEOUT_S,
    FORMAT_VERSION,
    REBUILD_ADVICE,
    SYNCHRONOUS,
)

__all__ = [
    "APPLICATION_ID",
    "BOUNDS_ATOL",
    "BUSY_TIMEOUT_S",
    "FORMAT_VERSION",
    "OUTCOME_RESERVED_KEYS",
    "REBUILD_ADVICE",
    "RESOLUTION_RTOL",
    "SYNCHRONOUS",
    "WEIGHT_NOISE_RTOL",
    "ExperienceStore",
    "Fingerprint",
    "HMSPull",
]
