"""Sample the shipped tank as a sonar-like point cloud, and check that planning on it is safe.

    python scripts/make_tank_cloud.py --out tank_cloud.ply            # cloud + tank_cloud.yaml
    python scripts/make_tank_cloud.py --out tank_cloud.ply --check    # + plan on cloud vs primitives

The surfaces of every obstacle of a scene (default: the shipped ``tank.yaml``; boxes, cylinders,
spheres) are sampled on a jittered grid of ``--spacing`` (m), cropped to the tank's interior
(``--crop``: wall faces outside the water and faces buried in another obstacle are not seen).
Each point then gets what a profiling sonar does to it: range noise along the ray from the sensor
(Gaussian, ``--noise`` m, clipped at 3 sigma), dropouts (``--dropout``), optionally back faces
lost (``--occlusion``: a point whose surface faces away from the sensor is not returned) and
spurious returns in the water (``--outliers``, a fraction of the points). Points are written in
the sensor frame (``--sensor x,y,z,qx,qy,qz,qw``, its pose in the world), next to a scene YAML
with one ``pointcloud`` entry carrying that frame, so ``ahmp plan --scene none --map CLOUD
--map-frame ...`` and ``--scene CLOUD.yaml`` plan in the sensed world. Seeded (``--seed``).

``--check`` plans the tank's goal legs (home to each goal, and the shipped start/goal pairs) with
RRTConnect in the primitive scene and in the cloud-only scene, re-checks every cloud path on the
exact primitive geometry (coal, padding 0, every non-adjacent self pair, 1 mm steps), and prints
both success rates and the number of cloud paths that are invalid among the primitives.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ahmp_ompl.octomap import pose_from_xyz_quat, save_points, transform_points
from ahmp_ompl.resources import default_scene
from ahmp_ompl.scene import Obstacle, Scene

#: Default sensor pose: 0.4 m behind the tank centre, 1.6 m up, looking along +x (identity).
DEFAULT_SENSOR = (-0.4, 0.0, 1.6, 0.0, 0.0, 0.0, 1.0)
#: Default crop box: the tank's interior (3.5 x 3.0 x 2.5 m) grown by 2 cm.
DEFAULT_CROP = (-1.77, -1.52, -0.02, 1.77, 1.52, 2.52)


def _rect(c: np.ndarray, u: np.ndarray, v: np.ndarray, n: np.ndarray, su: float, sv: float,
          spacing: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Jittered grid points on the rectangle c + a u + b v, |a| <= su/2, |b| <= sv/2."""
    nu, nv = max(1, math.ceil(su / spacing)), max(1, math.ceil(sv / spacing))
    a = (np.arange(nu)[:, None] + rng.random((nu, nv))) / nu - 0.5
    b = (np.arange(nv)[None, :] + rng.random((nu, nv))) / nv - 0.5
    pts = c + (a.reshape(-1, 1) * su) * u + (b.reshape(-1, 1) * sv) * v
    return pts, np.repeat(n[None, :], len(pts), axis=0)


def sample_obstacle(ob: Obstacle, spacing: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Surface points and outward normals of a primitive obstacle, in the world frame."""
    m = ob.pose.matrix()
    rot, t = m[:3, :3], m[:3, 3]
    parts: list[tuple[np.ndarray, np.ndarray]] = []
    e = np.eye(3)
    if ob.type == "box":
        assert ob.size is not None
        size = np.asarray(ob.size)
        for k in range(3):
            i, j = (k + 1) % 3, (k + 2) % 3
            for sgn in (-1.0, 1.0):
                parts.append(_rect(sgn * size[k] / 2 * e[k], e[i], e[j], sgn * e[k], size[i], size[j], spacing, rng))
    elif ob.type == "cylinder":
        assert ob.radius is not None and ob.length is not None
        r, h = ob.radius, ob.length
        na, nz = max(8, math.ceil(2 * math.pi * r / spacing)), max(1, math.ceil(h / spacing))
        ang = 2 * math.pi * (np.arange(na)[:, None] + rng.random((na, nz))) / na
        z = h * ((np.arange(nz)[None, :] + rng.random((na, nz))) / nz - 0.5)
        nrm = np.column_stack([np.cos(ang).ravel(), np.sin(ang).ravel(), np.zeros(ang.size)])
        parts.append((np.column_stack([r * nrm[:, :2], z.ravel()]), nrm))
        for sgn in (-1.0, 1.0):
            n_cap = max(1, math.ceil(math.pi * r * r / spacing**2))
            rr = r * np.sqrt(rng.random(n_cap))
            aa = 2 * math.pi * rng.random(n_cap)
            cap = np.column_stack([rr * np.cos(aa), rr * np.sin(aa), np.full(n_cap, sgn * h / 2)])
            parts.append((cap, np.repeat([[0.0, 0.0, sgn]], n_cap, axis=0)))
    elif ob.type == "sphere":
        assert ob.radius is not None
        n = max(16, math.ceil(4 * math.pi * ob.radius**2 / spacing**2))
        d = rng.normal(size=(n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        parts.append((ob.radius * d, d))
    else:
        raise SystemExit(f"obstacle {ob.name!r}: type {ob.type} cannot be sampled (boxes, cylinders, spheres)")
    pts = np.vstack([p for p, _ in parts])
    nrm = np.vstack([n for _, n in parts])
    return pts @ rot.T + t, nrm @ rot.T


def _inside(ob: Obstacle, pts: np.ndarray, shrink: float) -> np.ndarray:
    """Points strictly inside a primitive obstacle (by more than ``shrink``)."""
    m = np.linalg.inv(ob.pose.matrix())
    loc = pts @ m[:3, :3].T + m[:3, 3]
    if ob.type == "box":
        assert ob.size is not None
        return np.all(np.abs(loc) < np.asarray(ob.size) / 2 - shrink, axis=1)
    if ob.type == "cylinder":
        assert ob.radius is not None and ob.length is not None
        return (np.hypot(loc[:, 0], loc[:, 1]) < ob.radius - shrink) & (np.abs(loc[:, 2]) < ob.length / 2 - shrink)
    if ob.type == "sphere":
        assert ob.radius is not None
        return np.linalg.norm(loc, axis=1) < ob.radius - shrink
    return np.zeros(len(pts), dtype=bool)


def make_cloud(scene: Scene, *, sensor: np.ndarray, spacing: float = 0.01, noise: float = 0.002,
               dropout: float = 0.1, occlusion: bool = False, outliers: float = 0.0,
               crop: tuple[float, ...] = DEFAULT_CROP, seed: int = 0) -> np.ndarray:
    """The sonar-like cloud of ``scene`` in the WORLD frame (see the module docstring)."""
    rng = np.random.default_rng(seed)
    obstacles = [o for o in scene if o.type in ("box", "cylinder", "sphere")]
    pts_l, nrm_l = [], []
    for ob in obstacles:
        p, n = sample_obstacle(ob, spacing, rng)
        buried = np.zeros(len(p), dtype=bool)
        for other in obstacles:
            if other is not ob:
                buried |= _inside(other, p, 1e-3)
        pts_l.append(p[~buried])
        nrm_l.append(n[~buried])
    pts, nrm = np.vstack(pts_l), np.vstack(nrm_l)
    lo, hi = np.asarray(crop[:3]), np.asarray(crop[3:])
    keep = np.all((pts >= lo) & (pts <= hi), axis=1)
    pts, nrm = pts[keep], nrm[keep]
    origin = sensor[:3, 3]
    ray = pts - origin
    rng_m = np.linalg.norm(ray, axis=1)
    ray /= np.maximum(rng_m, 1e-9)[:, None]
    if occlusion:
        facing = np.einsum("ij,ij->i", nrm, ray) < 0.0
        pts, ray = pts[facing], ray[facing]
    pts = pts + np.clip(rng.normal(0.0, noise, len(pts)), -3 * noise, 3 * noise)[:, None] * ray if noise > 0 else pts
    pts = pts[rng.random(len(pts)) >= dropout]
    n_out = int(round(outliers * len(pts)))
    if n_out:
        pts = np.vstack([pts, lo + (hi - lo) * rng.random((n_out, 3))])
    return pts


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    vals = tuple(float(v) for v in text.split(","))
    if len(vals) != n:
        raise SystemExit(f"{what} needs {n} comma-separated numbers, got {text!r}")
    return vals


def write_scene(path: Path, cloud: Path, frame: tuple[float, ...], resolution: float) -> None:
    """A scene YAML with one ``pointcloud`` entry (the cloud in its sensor frame)."""
    text = (
        "# Sonar-like point cloud of the shipped tank (scripts/make_tank_cloud.py); no primitives.\n"
        "name: tank_cloud\nversion: 1\nobstacles:\n"
        f"  - name: sonar\n    type: pointcloud\n    file: {cloud.name}\n"
        f"    frame: [{', '.join(f'{v:.6g}' for v in frame)}]\n    resolution: {resolution:g}\n"
    )
    path.write_text(text)


def check(cloud_yaml: Path, seed: int, time_limit: float, repeats: int) -> dict[str, object]:
    """Plan the tank's legs in both worlds; re-check the cloud's paths among the primitives."""
    from ompl import util as ou

    from ahmp_ompl.bench.problem import load_tank_goals
    from ahmp_ompl.collision import CollisionChecker
    from ahmp_ompl.ompl_planners import plan_with_ompl
    from ahmp_ompl.space import load_problem, seed_ompl

    ou.setLogLevel(ou.LOG_WARN)
    seed_ompl(seed + 1)
    prim = load_problem()
    cloud = load_problem(scene=Scene.from_yaml(cloud_yaml))
    home = prim.home
    _, goals = load_tank_goals()
    legs = [(home, np.asarray(g)) for g in goals]
    legs += [(np.asarray(goals[i]), np.asarray(goals[(i + 3) % len(goals)])) for i in range(len(goals))]
    judge = CollisionChecker(prim.context.robot, prim.context.scene, prim.context.checker.options.verifier())
    out: dict[str, object] = {"legs": len(legs) * repeats}
    invalid = 0
    for label, pb in (("primitives", prim), ("cloud", cloud)):
        ok = 0
        t0 = time.perf_counter()
        for _ in range(repeats):
            for s, g in legs:
                if not (pb.context.checker.is_valid(s) and pb.context.checker.is_valid(g)):
                    continue
                res = plan_with_ompl(pb.context, s, g, planner="rrtconnect", time_limit=time_limit)
                if not res.solved or res.path is None:
                    continue
                ok += 1
                if label == "cloud" and judge.first_invalid_segment(res.path, 0.001) is not None:
                    invalid += 1
        out[f"{label}_solved"] = ok
        out[f"{label}_seconds"] = round(time.perf_counter() - t0, 2)
    out["cloud_invalid_among_primitives"] = invalid
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", type=Path, default=None, help="scene YAML to sample (default: the shipped tank)")
    ap.add_argument("--out", type=Path, default=Path("tank_cloud.ply"), help="cloud file (.ply, .pcd, .npy)")
    ap.add_argument("--sensor", default=",".join(map(str, DEFAULT_SENSOR)), help="sensor pose x,y,z,qx,qy,qz,qw")
    ap.add_argument("--spacing", type=float, default=0.01, help="surface sample spacing, m (default 0.01)")
    ap.add_argument("--noise", type=float, default=0.002, help="range noise sigma, m (default 0.002)")
    ap.add_argument("--dropout", type=float, default=0.1, help="fraction of returns lost (default 0.1)")
    ap.add_argument("--occlusion", action="store_true", help="lose the faces turned away from the sensor")
    ap.add_argument("--outliers", type=float, default=0.0, help="spurious returns, fraction of the points")
    ap.add_argument("--crop", default=",".join(map(str, DEFAULT_CROP)), help="xmin,ymin,zmin,xmax,ymax,zmax")
    ap.add_argument("--resolution", type=float, default=0.02, help="octree cell size in the scene YAML")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--check", action="store_true", help="plan the tank legs on the cloud and on the primitives")
    ap.add_argument("--time", type=float, default=1.0, help="--check: time limit per leg, s")
    ap.add_argument("--repeats", type=int, default=2, help="--check: runs of every leg")
    ap.add_argument("--smoke", action="store_true", help="a run of seconds with tiny sizes (CI: the script works; no figures)")
    args = ap.parse_args(argv)
    if args.smoke:
        from _smoke import smoke_dir  # noqa: PLC0415 - scripts/ helper

        args.spacing, args.out, args.check = 0.05, smoke_dir() / "tank_cloud.ply", False
    frame = _floats(args.sensor, 7, "--sensor")
    sensor = pose_from_xyz_quat(frame)
    scene = Scene.from_yaml(args.scene or default_scene())
    world = make_cloud(scene, sensor=sensor, spacing=args.spacing, noise=args.noise, dropout=args.dropout,
                       occlusion=args.occlusion, outliers=args.outliers, crop=_floats(args.crop, 6, "--crop"),
                       seed=args.seed)
    local = transform_points(world, np.linalg.inv(sensor))
    save_points(args.out, local)
    yaml_path = args.out.with_suffix(".yaml")
    write_scene(yaml_path, args.out, frame, args.resolution)
    print(f"{len(local)} points -> {args.out} (sensor frame), scene {yaml_path}")
    if args.check:
        print(json.dumps(check(yaml_path, args.seed, args.time, args.repeats), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
