"""Occupancy maps from point clouds: the cells, the octrees both collision backends check, the
cells a map update changed, and the point-cloud file formats.

An :class:`OccupancyMap` is the set of occupied cells of a fixed world-frame grid of
``resolution`` (default 2 cm): a point ``p`` occupies the cell ``floor(p / resolution)``, the box
``[k, k + 1) * resolution`` per axis; the grid is octomap's (key = cell index + 2^15, tree depth
16), so the same cells are the leaves of a ``coal.OcTree`` (pinocchio+coal backend) and of a
python-fcl ``fcl.OcTree`` (the second backend, built from octomap's binary stream). A map is
immutable: :meth:`OccupancyMap.updated` returns the new map and the cells that changed, which a
:class:`MapChange` records and a :class:`ChangeRegion` answers "does this box come near a changed
cell?" for many boxes at once (a 3-D prefix sum over a grid of the changed cells).

Point clouds: ``.npy`` (an (N, 3) array, or (N, >=3) whose first three columns are x, y, z),
``.ply`` (``plyfile``, the ``vertex`` element's x, y, z) and ``.pcd`` (``pypcd4``); both readers
are in the optional ``maps`` extra. Points may be in a sensor frame with a pose (a 4x4 matrix;
:func:`pose_from_xyz_quat` builds one from ``x, y, z, qx, qy, qz, qw``).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .errors import OptionsError, SceneError

logger = logging.getLogger(__name__)

#: Default cell size (m) of an occupancy map.
DEFAULT_RESOLUTION = 0.02
#: octomap's tree depth and key offset: keys are 16-bit, cell index + 2^15.
TREE_DEPTH = 16
KEY_OFFSET = 1 << (TREE_DEPTH - 1)
#: Cell size (m) of a :class:`ChangeRegion`'s grid at least (else the map's resolution): changed
#: cells are rounded out to it (conservative: a coarser grid gives more false "near" answers).
REGION_STEP = 0.02
#: Cells of a :class:`ChangeRegion` grid at most: the grid spans only the changed cells' bounding
#: box and is coarsened (by doubling its step, conservatively) when that box is large.
MAX_REGION_CELLS = 1 << 21
#: Update modes of :meth:`OccupancyMap.updated`.
UPDATE_MODES = ("replace", "merge")
POINT_FORMATS = (".npy", ".ply", ".pcd")
#: Largest | |q| - 1 | of a pose quaternion that is taken as a unit quaternion typed with few
#: decimals (and normalised); a larger one is refused, never silently rescaled. tf2 uses the
#: same 0.01 before it rejects a transform's quaternion.
QUATERNION_NORM_TOLERANCE = 0.01

_B = np.int64(21)  # bits per axis in a packed cell code (keys < 2^16 fit)
_MASK = (np.int64(1) << _B) - 1


def pose_from_xyz_quat(values: Sequence[float] | np.ndarray) -> np.ndarray:
    """4x4 transform from ``x, y, z, qx, qy, qz, qw``: the quaternion must be a unit one within
    :data:`QUATERNION_NORM_TOLERANCE` (it is then normalised).

    Raises:
        OptionsError: not 7 finite numbers, or a quaternion whose norm is not 1 (the message
            states the norm).
    """
    v = [float(x) for x in np.asarray(values, dtype=float).reshape(-1)]
    if len(v) != 7 or not all(math.isfinite(x) for x in v):
        shown = ", ".join(f"{x:g}" for x in v)
        raise OptionsError(f"a pose needs 7 finite numbers x,y,z,qx,qy,qz,qw, got {len(v)}: [{shown}]")
    x, y, z, qx, qy, qz, qw = v
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if n < 1e-9:
        raise OptionsError("the pose quaternion is zero; give a unit quaternion qx,qy,qz,qw (identity: 0,0,0,1)")
    if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise OptionsError(
            f"the pose quaternion ({qx:g}, {qy:g}, {qz:g}, {qw:g}) has norm {n:.6g}, not 1 (within "
            f"{QUATERNION_NORM_TOLERANCE:g}); give a unit quaternion qx,qy,qz,qw (identity: 0,0,0,1)"
        )
    qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    m = np.eye(4)
    m[:3, :3] = [
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ]
    m[:3, 3] = (x, y, z)
    return m


def transform_points(points: np.ndarray, pose: np.ndarray | None) -> np.ndarray:
    """``points`` (N, 3) moved by the 4x4 ``pose`` (``None``: unchanged), as float64."""
    pts = as_points(points)
    if pose is None:
        return pts
    m = np.asarray(pose, dtype=float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise OptionsError(f"a map pose must be a finite 4x4 transform, got shape {m.shape}")
    return pts @ m[:3, :3].T + m[:3, 3]


def _finite_rows(arr: np.ndarray) -> np.ndarray:
    """Mask of the rows of an (N, 3) array whose coordinates are all finite."""
    return np.all(np.isfinite(arr), axis=1)


def as_points(points: Any) -> np.ndarray:
    """An (N, 3) float64 array of finite points; rows with NaN or inf are dropped with a warning
    that counts them (a file's cloud: :func:`read_point_cloud`, which refuses an empty one)."""
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise SceneError(f"a point cloud must be an (N, 3) array, got shape {arr.shape}")
    arr = arr[:, :3]
    keep = _finite_rows(arr)
    if not keep.all():
        logger.warning("dropped %d of %d points with NaN or inf coordinates", int((~keep).sum()), len(arr))
    return np.ascontiguousarray(arr[keep])


@dataclass(frozen=True)
class PointCloudFile:
    """The points of a point-cloud file (:func:`read_point_cloud`).

    Attributes:
        path: the file.
        points: (N, 3) float64, the rows whose x, y, z are all finite (N >= 1).
        rows: points the file holds.
        dropped: rows dropped because a coordinate was NaN or inf (``rows - N``).
    """

    path: Path
    points: np.ndarray
    rows: int
    dropped: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (file, points kept, rows read, non-finite rows dropped)."""
        return {"file": str(self.path), "points": int(len(self.points)), "rows": self.rows,
                "dropped_nonfinite": self.dropped}


def _raw_rows(p: Path, ext: str) -> np.ndarray:
    """The (N, >=3) x, y, z rows of a cloud file, every size the header declares checked."""
    if ext == ".npy":
        arr = np.load(p, allow_pickle=False)
        if arr.dtype.names is not None or not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"holds a {arr.dtype} array, not numbers")
        if arr.ndim != 2 or arr.shape[1] < 3:
            if arr.size == 0:
                raise ValueError("the array is empty (no points)")
            raise ValueError(f"holds an array of shape {arr.shape}; a point cloud is (N, 3) or (N, >=3) x, y, z rows")
        return np.asarray(arr, dtype=float)
    if ext == ".ply":
        from plyfile import PlyData, PlyParseError

        try:
            data = PlyData.read(str(p))
        except PlyParseError as exc:
            raise ValueError(f"malformed or truncated PLY: {exc}") from None
        names = [e.name for e in data.elements]
        if "vertex" not in names:
            raise ValueError(f"no 'vertex' element (elements: {', '.join(names) or 'none'})")
        vert = data["vertex"]
        props = [pr.name for pr in vert.properties]
        missing = [a for a in "xyz" if a not in props]
        if missing:
            raise ValueError(f"the vertex element has no {', '.join(missing)} (properties: {', '.join(props)})")
        return np.column_stack([np.asarray(vert[a], dtype=float) for a in "xyz"]).reshape(-1, 3)
    from pypcd4 import PointCloud

    pc = PointCloud.from_path(p)
    meta = pc.metadata
    held = len(pc.pc_data)
    declared = int(meta.points)
    if held != declared:
        raise ValueError(f"truncated or malformed PCD: the header says POINTS {declared}, the file holds {held} rows")
    if int(meta.width) * int(meta.height) != declared:
        raise ValueError(f"malformed PCD header: WIDTH {meta.width} x HEIGHT {meta.height} is not POINTS {declared}")
    missing = [a for a in "xyz" if a not in meta.fields]
    if missing:
        raise ValueError(f"no field {', '.join(missing)} (fields: {', '.join(meta.fields)})")
    return np.asarray(pc.numpy(("x", "y", "z")), dtype=float).reshape(-1, 3)


def read_point_cloud(path: str | os.PathLike[str]) -> PointCloudFile:
    """The points of a ``.npy``, ``.ply`` or ``.pcd`` file (see the module docstring), refused
    when malformed: a file cut short (fewer rows than its header declares), no x, y, z, no
    points, or no point with finite coordinates. Rows with NaN or inf are dropped and counted
    (:attr:`PointCloudFile.dropped`), never silently.

    Raises:
        SceneError: the file is missing, of an unknown format, malformed or empty; the message
            names the file and what is wrong.
    """
    p = Path(path).expanduser()
    if not p.is_file():
        raise SceneError(f"point cloud file not found: {path}")
    ext = p.suffix.lower()
    if ext not in POINT_FORMATS:
        raise SceneError(f"{p}: unknown point cloud format {ext!r}; use one of {', '.join(POINT_FORMATS)}")
    try:
        raw = _raw_rows(p, ext)
    except ImportError as exc:
        raise SceneError(f"reading {p.name} needs {exc.name}: pip install 'ahmp_ompl[maps]'") from exc
    except (OSError, ValueError, KeyError, IndexError, TypeError, EOFError) as exc:
        raise SceneError(f"{p}: not a readable {ext} point cloud ({exc})") from exc
    arr = raw[:, :3]
    if len(arr) == 0:
        raise SceneError(f"{p}: the point cloud is empty (0 points)")
    keep = _finite_rows(arr)
    if not keep.any():
        raise SceneError(f"{p}: all {len(arr)} points have NaN or inf coordinates; there is nothing to map")
    return PointCloudFile(p, np.ascontiguousarray(arr[keep]), int(len(arr)), int((~keep).sum()))


def load_points(path: str | os.PathLike[str]) -> np.ndarray:
    """Points (N, 3) of a point-cloud file (:func:`read_point_cloud`); dropped non-finite rows
    are counted in a warning naming the file."""
    cloud = read_point_cloud(path)
    if cloud.dropped:
        logger.warning("%s: dropped %d of %d points with NaN or inf coordinates", cloud.path, cloud.dropped, cloud.rows)
    return cloud.points


def save_points(path: str | os.PathLike[str], points: np.ndarray) -> Path:
    """Write points (N, 3) as ``.npy``, binary ``.ply`` or binary ``.pcd`` (by the suffix)."""
    p = Path(path)
    pts = as_points(points).astype(np.float32)
    ext = p.suffix.lower()
    if ext == ".npy":
        np.save(p, pts)
    elif ext == ".ply":
        from plyfile import PlyData, PlyElement

        rec = np.empty(len(pts), dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
        rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
        PlyData([PlyElement.describe(rec, "vertex")]).write(str(p))
    elif ext == ".pcd":
        from pypcd4 import PointCloud

        PointCloud.from_xyz_points(pts).save(p)
    else:
        raise SceneError(f"{p}: unknown point cloud format {ext!r}; use one of {', '.join(POINT_FORMATS)}")
    return p


def _pack(keys: np.ndarray) -> np.ndarray:
    k = keys.astype(np.int64)
    return (k[:, 0] << (2 * _B)) | (k[:, 1] << _B) | k[:, 2]


def _unpack(codes: np.ndarray) -> np.ndarray:
    return np.column_stack([(codes >> (2 * _B)) & _MASK, (codes >> _B) & _MASK, codes & _MASK])


@dataclass(frozen=True)
class MapChange:
    """The cells one map update changed (added or cleared), as octomap keys (M, 3)."""

    keys: np.ndarray
    resolution: float

    @property
    def n_cells(self) -> int:
        """Number of changed cells."""
        return int(len(self.keys))


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """Occupied cells of the world-frame grid of ``resolution`` (see the module docstring).

    Build one with :meth:`from_points`; ``codes`` are the sorted packed cell keys, ``counts``
    the points that fell in each cell (the map's evidence: few points, a sparse or noisy return).
    """

    resolution: float = DEFAULT_RESOLUTION
    codes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    counts: np.ndarray | None = None

    def __post_init__(self) -> None:
        r = self.resolution
        if not (isinstance(r, (int, float)) and math.isfinite(r) and 1e-4 <= r <= 1.0):
            raise OptionsError(f"map resolution must be in [0.0001, 1] m, got {r!r}")
        if self.counts is None:
            object.__setattr__(self, "counts", np.ones(self.codes.size, dtype=np.int64))

    @classmethod
    def from_points(
        cls, points: Any, resolution: float = DEFAULT_RESOLUTION, pose: np.ndarray | None = None
    ) -> OccupancyMap:
        """The cells occupied by ``points`` (world frame, or a sensor frame moved by ``pose``)."""
        empty = cls(resolution)
        codes, counts = empty._codes_of(transform_points(points, pose))
        return cls(resolution, codes, counts)

    def _codes_of(self, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.floor(world_points / self.resolution)
        lim = KEY_OFFSET - 1
        inside = np.all((idx >= -KEY_OFFSET) & (idx <= lim), axis=1)
        if not inside.all():
            raise SceneError(
                f"{int((~inside).sum())} points lie beyond the map's reach "
                f"(+-{KEY_OFFSET * self.resolution:.0f} m at {self.resolution} m cells)"
            )
        codes, counts = np.unique(_pack(idx.astype(np.int64) + KEY_OFFSET), return_counts=True)
        return codes, counts.astype(np.int64)

    @property
    def n_cells(self) -> int:
        """Number of occupied cells."""
        return int(self.codes.size)

    def keys(self) -> np.ndarray:
        """Octomap keys (N, 3) of the occupied cells."""
        return _unpack(self.codes)

    def centers(self) -> np.ndarray:
        """World-frame centres (N, 3) of the occupied cells (computed once; read-only)."""
        return self._centers

    @functools.cached_property
    def _centers(self) -> np.ndarray:
        c = (self.keys() - KEY_OFFSET + 0.5) * self.resolution
        c.setflags(write=False)
        return c

    def aabb(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World-frame (lo, hi) corners of the occupied cells, ``None`` when empty."""
        if not self.n_cells:
            return None
        k = self.keys() - KEY_OFFSET
        return k.min(axis=0) * self.resolution, (k.max(axis=0) + 1) * self.resolution

    def occupied(self, points: Any) -> np.ndarray:
        """For each world point, True when its cell is occupied."""
        codes = self._codes_of_all(as_points(points))
        pos = np.clip(np.searchsorted(self.codes, codes), 0, max(self.n_cells - 1, 0))
        return (self.codes[pos] == codes) if self.n_cells else np.zeros(len(codes), dtype=bool)

    def _codes_of_all(self, world_points: np.ndarray) -> np.ndarray:
        idx = np.floor(world_points / self.resolution).astype(np.int64) + KEY_OFFSET
        return _pack(np.clip(idx, 0, 2 * KEY_OFFSET - 1))

    def updated(
        self, points: Any, pose: np.ndarray | None = None, mode: Literal["replace", "merge"] = "replace"
    ) -> tuple[OccupancyMap, MapChange]:
        """The map after a scan: ``replace`` makes the scan the whole map (cells it does not see
        are cleared), ``merge`` adds its cells. Returns the new map and the changed cells."""
        if mode not in UPDATE_MODES:
            raise OptionsError(f"map update mode {mode!r} is unknown; choose one of {', '.join(UPDATE_MODES)}")
        new, new_counts = self._codes_of(transform_points(points, pose))
        if mode == "merge":
            changed = np.setdiff1d(new, self.codes, assume_unique=True)
            codes = np.union1d(self.codes, new)
            counts = np.zeros(codes.size, dtype=np.int64)
            assert self.counts is not None
            counts[np.searchsorted(codes, self.codes)] += self.counts
            counts[np.searchsorted(codes, new)] += new_counts
        else:
            changed = np.setxor1d(self.codes, new, assume_unique=True)
            codes, counts = new, new_counts
        return OccupancyMap(self.resolution, codes, counts), MapChange(_unpack(changed), self.resolution)

    def cells_in_boxes(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the occupied cells whose centre lies in any box ``[lo[i], hi[i]]``."""
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        if not self.n_cells or not len(lo):
            return np.zeros(0, dtype=np.int64)
        c = self.centers()
        cand = np.flatnonzero(np.all((c >= lo.min(axis=0)) & (c <= hi.max(axis=0)), axis=1))
        if not cand.size:
            return cand
        inside = np.zeros(cand.size, dtype=bool)
        cc = c[cand]
        for a, b in zip(lo, hi, strict=True):
            inside |= np.all((cc >= a) & (cc <= b), axis=1)
        return cand[inside]

    def change_all(self) -> MapChange:
        """Every occupied cell as a change (the map appeared or disappeared)."""
        return MapChange(self.keys(), self.resolution)

    def fingerprint(self) -> str:
        """A digest of the resolution and the cells."""
        h = hashlib.sha256(repr(float(self.resolution)).encode())
        h.update(np.ascontiguousarray(self.codes).tobytes())
        return h.hexdigest()[:16]

    def __repr__(self) -> str:  # scene fingerprints use repr: keep it short and content-based
        return f"OccupancyMap(resolution={self.resolution}, cells={self.n_cells}, sha={self.fingerprint()})"

    # ------------------------------------------------------------------ octrees
    def coal_octree(self) -> Any:
        """The occupied cells as a ``coal.OcTree`` (cells are boxes of the resolution)."""
        import coal

        pts = self.centers() if self.n_cells else np.zeros((0, 3))
        return coal.makeOctree(np.ascontiguousarray(pts, dtype=float), float(self.resolution))

    def octomap_binary(self) -> bytes:
        """octomap's binary stream (``OcTree::readBinaryData``) of the cells: every inner node in
        depth-first order, two bytes of 2-bit child codes (11 inner, 01 occupied leaf, 00 none)."""
        if not self.n_cells:
            return bytes(2)
        keys = self.keys().astype(np.int64)
        morton = np.zeros(len(keys), dtype=np.int64)
        for b in range(TREE_DEPTH):
            child = ((keys[:, 0] >> b) & 1) | (((keys[:, 1] >> b) & 1) << 1) | (((keys[:, 2] >> b) & 1) << 2)
            morton |= child << (3 * b)
        morton = np.unique(morton)
        order_keys, levels, words = [], [], []
        for level in range(TREE_DEPTH):  # inner nodes at depth `level`, children at level + 1
            shift_child = 3 * (TREE_DEPTH - level - 1)
            children = np.unique(morton >> shift_child)
            parents, inv = np.unique(children >> 3, return_inverse=True)
            code = 0b11 if level + 1 < TREE_DEPTH else 0b10  # bit 2i clear, 2i+1 set: occupied
            word = np.zeros(len(parents), dtype=np.int64)
            np.bitwise_or.at(word, inv, np.int64(code) << (2 * (children & 7)))
            order_keys.append(parents << (shift_child + 3))
            levels.append(np.full(len(parents), level))
            words.append(word)
        pk, lv, wd = np.concatenate(order_keys), np.concatenate(levels), np.concatenate(words)
        order = np.lexsort((lv, pk))  # preorder: by path, a parent before its first child
        w = wd[order]
        out = np.empty(2 * len(w), dtype=np.uint8)
        out[0::2] = w & 0xFF
        out[1::2] = (w >> 8) & 0xFF
        return out.tobytes()

    def fcl_octree(self) -> Any:
        """The occupied cells as a python-fcl ``fcl.OcTree``."""
        import fcl

        data = np.frombuffer(self.octomap_binary(), dtype=np.int8).tolist()
        return fcl.OcTree(float(self.resolution), data=data)


class ChangeRegion:
    """The union of changed cells, each inflated by ``inflate`` (m), asked for many boxes at once.

    Args:
        changes: the map changes (cells of any resolutions).
        inflate: margin (m) added around every changed cell.
    """

    def __init__(self, changes: Sequence[MapChange], inflate: float = 0.0) -> None:
        los, his = [], []
        for ch in changes:
            if ch.n_cells:
                lo = (ch.keys - KEY_OFFSET) * ch.resolution - inflate
                los.append(lo)
                his.append(lo + ch.resolution + 2 * inflate)
        self.n_cells = int(sum(len(x) for x in los))
        self._grid: np.ndarray | None = None
        if not los:
            return
        lo_all, hi_all = np.concatenate(los), np.concatenate(his)
        step = max(REGION_STEP, min(ch.resolution for ch in changes if ch.n_cells))
        self.origin = lo_all.min(axis=0)
        extent = hi_all.max(axis=0) - self.origin
        while float(np.prod(np.floor(extent / step) + 1)) > MAX_REGION_CELLS:
            step *= 2.0
        self.step = step
        shape = (np.floor(extent / step).astype(np.int64) + 1)
        i0 = np.floor((lo_all - self.origin) / step).astype(np.int64)
        i1 = np.minimum(np.floor((hi_all - self.origin) / step).astype(np.int64), shape - 1)
        marks = np.zeros(tuple(shape), dtype=bool)
        span = int((i1 - i0).max()) + 1
        for dx in range(span):
            for dy in range(span):
                for dz in range(span):
                    d = np.array([dx, dy, dz])
                    sel = np.all(i0 + d <= i1, axis=1)
                    k = i0[sel] + d
                    marks[k[:, 0], k[:, 1], k[:, 2]] = True
        s = np.zeros(tuple(shape + 1), dtype=np.int32)
        s[1:, 1:, 1:] = marks.cumsum(0, dtype=np.int32).cumsum(1).cumsum(2)
        self._grid = s
        self._shape = shape

    @property
    def empty(self) -> bool:
        """True when no cell changed."""
        return self._grid is None

    def hits(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """For boxes ``[lo[i], hi[i]]`` (world frame, (N, 3) each): True where the box meets the
        region (conservative: the region's grid cells are rounded outwards)."""
        lo = np.atleast_2d(np.asarray(lo, dtype=float))
        hi = np.atleast_2d(np.asarray(hi, dtype=float))
        if self._grid is None:
            return np.zeros(len(lo), dtype=bool)
        shape = self._shape
        a = np.floor((lo - self.origin) / self.step).astype(np.int64)
        b = np.floor((hi - self.origin) / self.step).astype(np.int64)
        outside = np.any((b < 0) | (a > shape - 1), axis=1)
        a = np.clip(a, 0, shape - 1)
        b = np.clip(b, 0, shape - 1) + 1
        s = self._grid
        x0, y0, z0, x1, y1, z1 = a[:, 0], a[:, 1], a[:, 2], b[:, 0], b[:, 1], b[:, 2]
        total = (
            s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
            + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0]
        )
        return (total > 0) & ~outside


__all__ = [
    "DEFAULT_RESOLUTION",
    "ChangeRegion",
    "MapChange",
    "OccupancyMap",
    "PointCloudFile",
    "QUATERNION_NORM_TOLERANCE",
    "as_points",
    "load_points",
    "pose_from_xyz_quat",
    "read_point_cloud",
    "save_points",
    "transform_points",
]
