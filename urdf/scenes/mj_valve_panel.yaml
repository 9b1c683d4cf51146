# MuJoCo benchmark scene (ahmp bench --config bn-mujoco): the gap scene's tank (urdf/scenes/gap.yaml,
# same world frame and robot pose) with other structures in front of the vehicle, x ~0.47, across
# the sweep of the Alpha 5. Inspection poses: gap_goals.yaml's, those collision-free here.
# A valve panel (0.04 m thick plate, z 0.35-0.95) with three valve stems (r 0.03) sticking
# out towards the vehicle.
name: mj_valve_panel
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
  - name: panel
    type: box
    size: [0.04, 0.50, 0.60]
    pose: {xyz: [0.55, 0.0, 0.65], rpy: [0.0, 0.0, 0.0]}
  - name: valve_port
    type: cylinder
    radius: 0.03
    length: 0.10
    pose: {xyz: [0.48, 0.15, 0.80], rpy: [0.0, 1.5707963, 0.0]}
  - name: valve_centre
    type: cylinder
    radius: 0.03
    length: 0.10
    pose: {xyz: [0.48, 0.0, 0.60], rpy: [0.0, 1.5707963, 0.0]}
  - name: valve_starboard
    type: cylinder
    radius: 0.03
    length: 0.10
    pose: {xyz: [0.48, -0.15, 0.80], rpy: [0.0, 1.5707963, 0.0]}
