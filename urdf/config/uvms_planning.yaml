# A planning set-up for the shipped UVMS in the test tank, as a team would check it into its own
# repository: `ahmp roadmap build --config urdf/config/uvms_planning.yaml --store uvms.ahmp` grows
# the store once, `ahmp plan --config urdf/config/uvms_planning.yaml --store uvms.ahmp --goals
# urdf/scenes/tank_goals.yaml` plans from it. Keys are the commands' long options (a flag on the command line wins over the file);
# `ahmp:` holds AHMPOptions fields. Relative paths are relative to this file's folder.
robot: ../uvms.urdf
scene: ../scenes/tank.yaml
srdf: ../uvms.srdf
backend: coal            # collision backend: coal (default) or fcl
planner: ahmp            # rrt | rrtconnect | prm | prmstar | ahmp
time: 5.0                # planning time limit per leg, s
seed: 0
samples: 3000            # roadmap milestones
# store: uvms.ahmp       # experience store (roadmap, cached motions, network), relative to this
                         # file; here it is given with --store so the shipped folder stays clean
evidence:                # sensor readings for the Bayesian network (docs/guide.md)
  current: 0.2           # m/s
  visibility: 0.8        # 0..1
  skerr: 0.03            # station-keeping error, m
ahmp:
  tau: 0.8               # off-ramp radius, rad
  w_uncertainty: 3.0     # weight of the network's risk in the search cost
