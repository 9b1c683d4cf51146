"""Library values that the ``ahmp`` parser shows in its help, readable without importing the library.

``ahmp --help`` and ``ahmp COMMAND --help`` build the whole parser. Importing the modules that own
these values would load numpy, OMPL, pinocchio, coal or scipy (seconds on a loaded machine) only to
print a default, so the parser reads them here. Each value is a copy of one named constant;
``tests/test_startup.py`` checks that every copy equals the library's value, so they cannot drift.
"""

from __future__ import annotations

#: ``ahmp_ompl.collision.DEFAULT_PADDING``: the collision model's safety margin, m.
DEFAULT_PADDING = 0.005
#: ``ahmp_ompl.collision.rule.DEFAULT_MOTION_RESOLUTION``: joint-space step between validity
#: checks along a motion before the certificate tightens it.
DEFAULT_MOTION_RESOLUTION = 0.02
#: ``ahmp_ompl.octomap.DEFAULT_RESOLUTION``: the octree cell size of a point-cloud map, m.
DEFAULT_MAP_RESOLUTION = 0.02
#: ``AHMPOptions.max_samples``: roadmap milestones when a command builds one.
DEFAULT_SAMPLES = 5000
#: ``RoadmapOptions.k_neighbors`` (owned there): PRM neighbours per milestone.
DEFAULT_K_NEIGHBORS = 10
#: ``RoadmapOptions.seed`` (owned there): seed of the roadmap sampler.
DEFAULT_SEED = 0
#: ``ahmp_ompl.ahmp.options.ROADMAP_MODES``: how a new roadmap's edges are checked (``--roadmap``).
ROADMAP_MODES = ("eager", "lazy")
#: ``sorted(ahmp_ompl.bench.CONFIGS) + sorted(ahmp_ompl.bench.bn.BN_CONFIGS)``: ``ahmp bench --config``.
BENCH_CONFIG_NAMES = ("paper", "smoke", "wholebody", "wholebody-smoke", "bn", "bn-smoke",
                      "bn-mujoco", "bn-mujoco-medium", "bn-mujoco-smoke")
#: ``ahmp_ompl.bench.executors.EXECUTORS``: where ``ahmp bench`` runs its tasks.
BENCH_EXECUTORS = ("local", "ray")
#: ``ahmp_ompl.bench.result_file.RESULT_FILE``: the saved result ``ahmp bench --rewrite`` reads.
BENCH_RESULT_FILE = "bench_result.json"
#: ``ahmp_ompl.bench.executors.RAY_INSTALL_HINT``: how to install the ``ray`` extra.
RAY_INSTALL_HINT = "install it with: pip install 'ahmp_ompl[ray]' (or: pip install 'ray>=2.61')"
#: ``ahmp_ompl.viewer.layers.DEFAULT_EDGE_CAP``: roadmap edges ``ahmp view`` draws by default (nearest the motion).
VIEW_EDGE_CAP = 300
#: ``ahmp_ompl.viewer.server.DEFAULT_HOST``: the viewer binds this address only.
VIEW_HOST = "127.0.0.1"
#: ``ahmp_ompl.viewer.server.DEFAULT_PORT``: the viewer's first port to try.
VIEW_PORT = 8080
#: ``ahmp_ompl.trajectory.options.MODES``: the trajectory modes of ``--mode``.
TRAJECTORY_MODES = ("exact", "blend")
#: ``ahmp_ompl.trajectory.options.DEFAULT_ACCEL_TIME_S``: default acceleration = velocity limit / this (s).
DEFAULT_ACCEL_TIME_S = 0.5
#: ``ahmp_ompl.trajectory.options.DEFAULT_JERK_TIME_S``: default jerk = acceleration limit / this (s).
DEFAULT_JERK_TIME_S = 0.2
