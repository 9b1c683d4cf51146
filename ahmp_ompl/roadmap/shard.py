"""Sharded validation of a batched roadmap build: the blocks of
:func:`~ahmp_ompl.roadmap.batch.build_roadmap_batched` checked in worker processes (here) or in
Ray actors (:class:`~ahmp_ompl.bench.executors.RayBlockExecutor`), with the same answers as in
one thread.

A worker cannot share the caller's :class:`~ahmp_ompl.space.PlanningContext` (OMPL and coal
objects do not pickle), so it is given a :class:`ValidationSpec`: a small frozen description of
the planning set-up (the URDF and SRDF, by path and by content; the planning joints and the
values of the held ones; the scene's obstacles; the collision and space options; the reference
configuration; ``k_neighbors``) and a digest of what the caller's context computes from it.
Each worker builds its own context, checker and :class:`~ahmp_ompl.collision.certificate.FreeSpaceCertificate`
once, compares its digest with the caller's (a worker with other code or other files refuses
the work: the answers would differ), receives the roadmap vertices once, and then validates
spans of milestones with the one per-block computation,
:class:`~ahmp_ompl.roadmap.blocks.BlockValidator`, that the serial and thread paths call too.

A :class:`BlockExecutor` is anything with ``validate_blocks(spec, vertices, spans)`` yielding
one result per span **in span order**; :class:`ProcessBlockExecutor` is the local one (a pool
of ``spawn`` or ``forkserver`` processes). A failure in a worker (its set-up, a block, or the
process lost) raises :class:`~ahmp_ompl.errors.RoadmapBuildError` naming the block.
"""

from __future__ import annotations

import hashlib
import logging
import multiprocessing as mp
import os
import signal
import socket
import tempfile
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from ..collision.checker import CollisionOptions
from ..errors import OptionsError, RoadmapBuildError
from ..robot import RobotModel
from ..scene import Obstacle, Pose, Scene
from ..space import PlanningContext, SpaceOptions

if TYPE_CHECKING:
    from .blocks import BlockValidator

logger = logging.getLogger(__name__)

__all__ = [
    "MP_CONTEXTS",
    "BlockExecutor",
    "BlockResult",
    "ProcessBlockExecutor",
    "ShippedFile",
    "ValidationSpec",
    "block_name",
    "context_digest",
]

#: One block's answer: (earlier neighbour j, milestone i, valid, (states, evaluated, exact)).
BlockResult = tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int]]
#: Start methods of :class:`ProcessBlockExecutor` (``fork`` is not offered: OMPL and coal
#: objects and threads of the caller must not be copied into a worker).
MP_CONTEXTS = ("spawn", "forkserver")


def block_name(index: int, span: tuple[int, int]) -> str:
    """``block 3 (milestones 3000-3999)``: how errors name a block."""
    lo, hi = span
    return f"block {index} (milestones {lo}-{hi - 1})"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class ShippedFile:
    """A robot file shipped to a worker: its path on the caller's machine and its content.

    A worker uses the file at ``path`` when it exists there with the same content (so meshes
    next to a URDF resolve as on the caller), else writes ``data`` into a temporary folder
    under the same file name (nodes need no shared filesystem for mesh-free URDFs and SRDFs).
    """

    path: str
    data: bytes = field(repr=False)
    sha256: str = ""

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> ShippedFile:
        """The file at ``path`` (resolved), with its content and digest."""
        p = Path(path).resolve()
        data = p.read_bytes()
        return cls(str(p), data, _sha256(data))

    def local(self, folder: Path) -> Path:
        """A path to this content on this machine (``path`` itself, or a copy in ``folder``)."""
        p = Path(self.path)
        try:
            if p.is_file() and _sha256(p.read_bytes()) == self.sha256:
                return p
        except OSError:
            pass
        out = folder / p.name
        out.write_bytes(self.data)
        return out


def context_digest(ctx: PlanningContext) -> str:
    """SHA-256 over what a block's answers depend on, as ``ctx`` computes it: the robot file and
    joints, the checker's pairs, margins, certified step and scene, the motion step and OMPL's
    segment settings. Equal digests: a worker's context answers as the caller's does."""
    robot, checker = ctx.robot, ctx.checker
    opts = checker.options
    parts = (
        robot.urdf_hash, robot.joint_names, sorted(robot.fixed_values.items()),
        robot.lower.tolist(), robot.upper.tolist(),
        opts.backend, opts.padding, opts.self_padding, opts.self_collision, opts.self_pairs,
        sorted(map(tuple, checker.self_pairs)), sorted(map(tuple, checker.scene_pairs)),
        ctx.scene.fingerprint(), repr(checker.certified_step), repr(ctx.motion_step),
        np.asarray(checker.reference, dtype=float).tolist(),
        ctx.motion_rule.kernel_args,
    )
    return _sha256(repr(parts).encode())


@dataclass(frozen=True)
class ValidationSpec:
    """Everything a worker needs to validate blocks of a roadmap build (pickles to a few kB).

    Build it with :meth:`from_context`; a worker calls :meth:`validator` once.

    Attributes:
        urdf: the robot file. srdf: the SRDF of the collision options, if any.
        joints: planning joints, in order. fixed_values: values of the held movable joints.
        obstacles, scene_name, robot_pose: the scene as it is when the build starts.
        collision: the checker's options (its ``srdf`` is replaced by the worker's copy).
        space: the space options. reference: the checker's collision-free reference.
        vehicle_joints: the context's vehicle joints. k_neighbors: PRM's neighbours per milestone.
        digest: :func:`context_digest` of the caller's context.
    """

    urdf: ShippedFile
    srdf: ShippedFile | None
    joints: tuple[str, ...]
    fixed_values: tuple[tuple[str, float], ...]
    obstacles: tuple[Obstacle, ...]
    scene_name: str
    robot_pose: Pose
    collision: CollisionOptions
    space: SpaceOptions
    reference: tuple[float, ...]
    vehicle_joints: tuple[str, ...]
    k_neighbors: int
    digest: str

    def __post_init__(self) -> None:
        if isinstance(self.k_neighbors, bool) or not isinstance(self.k_neighbors, int) or self.k_neighbors < 1:
            raise OptionsError(f"ValidationSpec.k_neighbors must be an int >= 1, got {self.k_neighbors!r}")

    @classmethod
    def from_context(cls, ctx: PlanningContext, k_neighbors: int) -> ValidationSpec:
        """The spec of ``ctx`` (its robot, current scene and checker) for ``k_neighbors``."""
        checker = ctx.checker
        srdf = checker.options.srdf
        return cls(
            urdf=ShippedFile.read(ctx.robot.urdf_path),
            srdf=ShippedFile.read(srdf) if srdf is not None else None,
            joints=tuple(ctx.robot.joint_names),
            fixed_values=tuple(sorted((k, float(v)) for k, v in ctx.robot.fixed_values.items())),
            obstacles=tuple(ctx.scene),
            scene_name=ctx.scene.name,
            robot_pose=ctx.scene.robot_pose,
            collision=checker.options,
            space=ctx.options,
            reference=tuple(float(x) for x in np.asarray(checker.reference, dtype=float)),
            vehicle_joints=tuple(ctx.vehicle_joints),
            k_neighbors=int(k_neighbors),
            digest=context_digest(ctx),
        )

    def context(self, folder: Path) -> PlanningContext:
        """This set-up rebuilt on this machine (files written into ``folder`` when needed)."""
        urdf = self.urdf.local(folder)
        robot = RobotModel.from_urdf(urdf, joints=self.joints, fixed_values=dict(self.fixed_values))
        scene = Scene(self.obstacles, name=self.scene_name, robot_pose=self.robot_pose)
        # the caller's options were validated there; the SRDF path is the worker's copy
        coll = replace(self.collision, srdf=self.srdf.local(folder) if self.srdf is not None else None)
        return PlanningContext(robot, scene, collision=coll, options=self.space,
                               reference=np.asarray(self.reference, dtype=float),
                               vehicle_joints=self.vehicle_joints)

    def validator(self, vertices: np.ndarray) -> BlockValidator:
        """The block validator of this set-up over ``vertices``, built on this machine.

        Raises:
            RoadmapBuildError: the rebuilt context differs from the caller's (other code or
                files on this node), or the certificate does not apply.
        """
        from ..collision.certificate import FreeSpaceCertificate  # noqa: PLC0415 - numba: not at import
        from .blocks import BlockValidator  # noqa: PLC0415 - numba: not at import

        with tempfile.TemporaryDirectory(prefix="ahmp-shard-") as tmp:
            ctx = self.context(Path(tmp))
        here = context_digest(ctx)
        if here != self.digest:
            raise RoadmapBuildError(
                f"worker {_here()} rebuilt a planning set-up with digest {here[:12]}, the caller's is "
                f"{self.digest[:12]}: install the same ahmp_ompl (and robot files) on every node")
        cert = FreeSpaceCertificate.build(ctx.checker)
        if cert is None:
            raise RoadmapBuildError(f"worker {_here()}: the free-space certificate does not apply to this set-up")
        verts = np.array(vertices, dtype=float, copy=True)  # writable, owned by this process
        return BlockValidator(ctx, cert, verts, self.k_neighbors)


def _here() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


@runtime_checkable
class BlockExecutor(Protocol):
    """Validates the blocks of a roadmap build on workers built from a :class:`ValidationSpec`."""

    @property
    def workers(self) -> int:
        """Blocks validated at once."""
        ...

    def validate_blocks(self, spec: ValidationSpec, vertices: np.ndarray,
                        spans: Sequence[tuple[int, int]]) -> Iterator[BlockResult]:
        """One :data:`BlockResult` per span, in span order; a failure raises
        :class:`~ahmp_ompl.errors.RoadmapBuildError` naming the block."""
        ...


class BlockWorker:
    """A worker's state: the validator built once from the spec and the vertices (a Ray actor
    class too: one per worker, holding its built context)."""

    def __init__(self, spec: ValidationSpec, vertices: np.ndarray) -> None:
        self.where = _here()
        self.error: str | None = None
        self.check: BlockValidator | None = None
        try:
            self.check = spec.validator(vertices)
        except Exception as exc:  # reported with the first block it should have validated
            self.error = f"{type(exc).__name__}: {exc}"
            logger.debug("worker set-up failed", exc_info=True)

    def validate(self, index: int, span: tuple[int, int]) -> BlockResult:
        """The answers of block ``index`` (milestones ``span``)."""
        if self.check is None:
            raise RoadmapBuildError(f"{block_name(index, span)}: worker {self.where} could not set up: {self.error}")
        try:
            return self.check(span)
        except Exception as exc:
            raise RoadmapBuildError(
                f"{block_name(index, span)} failed on worker {self.where}: {type(exc).__name__}: {exc}") from exc


_WORKER: BlockWorker | None = None


def _init_process(spec: ValidationSpec, vertices: np.ndarray, log_level: int) -> None:
    """Pool initializer: build this process's :class:`BlockWorker` once. Ctrl-C reaches the
    whole process group: the workers ignore it, the caller decides (it stops the build after
    the block in progress and keeps what was validated)."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    logging.basicConfig(level=log_level, format="%(levelname)s %(name)s [worker]: %(message)s")
    _WORKER = BlockWorker(spec, vertices)


def _validate_in_process(index: int, span: tuple[int, int]) -> BlockResult:
    if _WORKER is None:
        raise RoadmapBuildError(f"{block_name(index, span)}: worker {_here()} has no spec (pool initializer not run)")
    return _WORKER.validate(index, span)


@dataclass(frozen=True)
class ProcessBlockExecutor:
    """Blocks validated in ``workers`` local processes (``concurrent.futures``), each built once
    from the spec (the vertices are pickled once per process, not per block). Results in span
    order, whatever the order they finish in.

    Attributes:
        workers: processes. start_method: ``spawn`` (default) or ``forkserver``.
        in_flight: blocks submitted ahead per worker (keeps every worker busy without queueing
            the whole build).
    """

    workers: int = 2
    start_method: str = "spawn"
    in_flight: int = 2

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise OptionsError(f"ProcessBlockExecutor.workers must be an int >= 1, got {self.workers!r}")
        if self.start_method not in MP_CONTEXTS:
            raise OptionsError(f"ProcessBlockExecutor.start_method must be one of {', '.join(MP_CONTEXTS)}, "
                               f"got {self.start_method!r}")
        if isinstance(self.in_flight, bool) or not isinstance(self.in_flight, int) or self.in_flight < 1:
            raise OptionsError(f"ProcessBlockExecutor.in_flight must be an int >= 1, got {self.in_flight!r}")

    def validate_blocks(self, spec: ValidationSpec, vertices: np.ndarray,
                        spans: Sequence[tuple[int, int]]) -> Iterator[BlockResult]:
        """See :meth:`BlockExecutor.validate_blocks`. Closing the iterator early (a build stopped
        by its termination condition) cancels the blocks not started."""
        mpctx = mp.get_context(self.start_method)
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mpctx, initializer=_init_process,
                                   initargs=(spec, np.asarray(vertices, dtype=float),
                                             logging.getLogger().getEffectiveLevel()))
        todo = list(enumerate(spans))
        todo.reverse()
        futures: list[tuple[int, tuple[int, int], Future[BlockResult]]] = []
        ahead = self.workers * self.in_flight
        try:
            while todo or futures:
                while todo and len(futures) < ahead:
                    i, span = todo.pop()
                    futures.append((i, span, pool.submit(_validate_in_process, i, span)))
                i, span, fut = futures.pop(0)
                try:
                    result = fut.result()
                except RoadmapBuildError:
                    raise
                except BrokenProcessPool as exc:
                    raise RoadmapBuildError(f"{block_name(i, span)}: a worker process was lost ({exc}); "
                                            "out of memory, or killed?") from exc
                except Exception as exc:
                    raise RoadmapBuildError(f"{block_name(i, span)} failed: {type(exc).__name__}: {exc}") from exc
                yield result
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

