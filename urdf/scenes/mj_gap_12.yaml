# MuJoCo benchmark scene (ahmp bench --config bn-mujoco): the gap scene's tank (urdf/scenes/gap.yaml,
# same world frame and robot pose) with other structures in front of the vehicle, x ~0.47, across
# the sweep of the Alpha 5. Inspection poses: gap_goals.yaml's, those collision-free here.
# A riser pipe (port) and a block (starboard) with a 0.12 m gap between them.
name: mj_gap_12
version: 1
robot_pose: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
obstacles:
  - name: floor
    type: box
    size: [3.7, 3.2, 0.1]
    pose: {xyz: [0.0, 0.0, -0.05], rpy: [0.0, 0.0, 0.0]}
  - name: wall_front        # +x
    type: box
    size: [0.1, 3.2, 2.5]
    pose: {xyz: [1.8, 0.0, 1.25], rpy: [0.0, 0.0, 0.0]}
  - name: wall_back         # -x
    type: box
    size: [0.1, 3.2, 2.5]
    pose: {xyz: [-1.8, 0.0, 1.25], rpy: [0.0, 0.0, 0.0]}
  - name: wall_left         # +y
    type: box
    size: [3.5, 0.1, 2.5]
    pose: {xyz: [0.0, 1.55, 1.25], rpy: [0.0, 0.0, 0.0]}
  - name: wall_right        # -y
    type: box
    size: [3.5, 0.1, 2.5]
    pose: {xyz: [0.0, -1.55, 1.25], rpy: [0.0, 0.0, 0.0]}
  - name: riser             # upright pipe r 0.05, floor to z 0.95; its starboard face at y 0.04
    type: cylinder
    radius: 0.05
    length: 0.95
    pose: {xyz: [0.47, 0.09, 0.475], rpy: [0.0, 0.0, 0.0]}
  - name: block             # upright box, faces y -0.080 .. -0.200: a 0.12 m gap
    type: box
    size: [0.15, 0.12, 0.90]
    pose: {xyz: [0.47, -0.140, 0.45], rpy: [0.0, 0.0, 0.0]}
