# MuJoCo benchmark scene (ahmp bench --config bn-mujoco): the gap scene's tank (urdf/scenes/gap.yaml,
# same world frame and robot pose) with other structures in front of the vehicle, x ~0.47, across
# the sweep of the Alpha 5. Inspection poses: gap_goals.yaml's, those collision-free here.
# A frame: two posts (0.06 m square) 0.16 m apart and a cross bar at z 0.70.
name: mj_frame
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
  - name: post_port
    type: box
    size: [0.06, 0.06, 0.95]
    pose: {xyz: [0.47, 0.11, 0.475], rpy: [0.0, 0.0, 0.0]}
  - name: post_starboard
    type: box
    size: [0.06, 0.06, 0.95]
    pose: {xyz: [0.47, -0.11, 0.475], rpy: [0.0, 0.0, 0.0]}
  - name: crossbar
    type: box
    size: [0.06, 0.28, 0.06]
    pose: {xyz: [0.47, 0.0, 0.70], rpy: [0.0, 0.0, 0.0]}
