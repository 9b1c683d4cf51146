# Test tank for the BlueROV2 Heavy + Reach Alpha 5 UVMS (urdf/uvms.urdf).
# World frame: origin at the centre of the tank floor, z up, x along the 3.5 m side.
# Tank interior: 3.5 (x) x 3.0 (y) x 2.5 (z) m (the paper's test tank); water surface at z = 2.5, no lid.
# Walls are 0.1 m thick boxes outside the interior; the floor box spans the walls' footprint.
# The robot root (urdf link `world`) sits at the world origin, so the vehicle's z equals the heave
# joint value (limits 0.60..1.90). The arm hangs under the vehicle front: x ~0.1..0.55, |y| < 0.4,
# z ~ heave-0.1 .. heave-0.6. The two obstacles below sit in that workspace, in front of the hull
# (hull front at x = 0.2285), so changing heave alone never hits them; only the arm can.
# Home (heave 1.2, e 3.1, d 0.7, c 0.4, b 2.1) is collision-free; about 7 % of uniform random
# in-limit configurations hit the scene and about 31 % hit the scene or themselves (26 % self).
# urdf/scenes/tank_goals.yaml holds goals and start/goal pairs whose straight segments hit them.
name: tank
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
  - name: pipe              # horizontal pipe along y (cylinder local z rotated onto world y by roll pi/2)
    type: cylinder
    radius: 0.05
    length: 1.2
    pose: {xyz: [0.36, 0.0, 0.75], rpy: [1.5707963267948966, 0.0, 0.0]}
  - name: block             # upright box beside the pipe, starboard side
    type: box
    size: [0.15, 0.15, 0.30]
    pose: {xyz: [0.32, -0.20, 0.80], rpy: [0.0, 0.0, 0.0]}
