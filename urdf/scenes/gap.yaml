# Gap scene for the Bayesian-network experiment (ahmp bench --config bn): the test tank of
# tank.yaml with its two structures moved so that a riser pipe and a block stand side by side in
# front of the vehicle with a narrow gap between them. World frame and robot root as in tank.yaml
# (origin at the centre of the tank floor, z up; the vehicle's z equals the heave joint).
#
# The arm (axis_e at x 0.19 under the vehicle front) sweeps its forearm around a vertical axis;
# the riser (port, +y) and the block (starboard, -y) stand across that sweep at x ~0.45, so a
# motion between a port and a starboard inspection pose either threads the 0.105 m gap between
# them (an Alpha 5 tube is 0.040 m thick: about 3 cm either side; the shortest way), folds the arm
# in between the structures and the hull, or lifts the arm over their tops with heave (the
# longest way, with the most clearance). The hull front (x 0.2285) is 0.19 m from the riser.
# urdf/scenes/gap_goals.yaml holds the inspection poses (tool near a structure) and the legs.
name: gap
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
  - name: riser             # upright pipe, port of the gap: r 0.05, floor to z 0.95
    type: cylinder
    radius: 0.05
    length: 0.95
    pose: {xyz: [0.47, 0.09, 0.475], rpy: [0.0, 0.0, 0.0]}
  - name: block             # upright box, starboard of the gap: faces y -0.065 .. -0.185, top z 0.90
    type: box
    size: [0.15, 0.12, 0.90]
    pose: {xyz: [0.47, -0.125, 0.45], rpy: [0.0, 0.0, 0.0]}
