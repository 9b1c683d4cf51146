<?xml version="1.0"?>
<!--
  Whole-body BlueROV2 Heavy + Reach Alpha 5 UVMS: the vehicle's x, y, z (heave) and yaw, then the arm.
  Root link: world (the robot root; the scene places it in the world, urdf/scenes/tank.yaml puts it at
  the centre of the tank floor). Planning joints, in URDF tree order:
  vehicle_x, vehicle_y, heave, yaw, axis_e, axis_d, axis_c, axis_b (8 DOF).
  The arm, the vehicle body and every collision primitive are those of urdf/uvms.urdf (see that file for
  the sources of each number); only the base chain differs. Roll and pitch are not joints: the BlueROV2
  Heavy holds them passively (righting moment), as it does in urdf/uvms.urdf.
  Written for ahmp_ompl from the numbers in uvms-facts.md; no vendor text or meshes.

  Base chain (world frame: x along the tank's 3.5 m side, z up):
    vehicle_x (prismatic, world x) -> vehicle_y (prismatic, world y) -> heave (prismatic, world z)
    -> yaw (revolute about world z) -> vehicle_base_link.
  The x/y/heave joints are world-frame translations (not body-frame surge/sway): a station-keeping
  controller commands world-frame set-points, and the translation joints then stay independent of yaw.

  Position limits, for the tank (interior x -1.75..1.75, y -1.5..1.5, z 0..2.5):
    vehicle_x -1.2..1.2 and vehicle_y -0.95..0.95: the vehicle centre keeps >= 0.55 m from every wall
      (hull half-diagonal 0.367 m, so the hull never reaches a wall at any yaw; the arm, which reaches
      ~0.55 m ahead of the centre, can, and is left to the collision checker);
    heave 0.6..1.9 as in urdf/uvms.urdf (top of the vehicle below the surface at 1.9);
    yaw -pi..pi, a BOUNDED revolute range, not a wrapping (continuous) joint: the planning space is a
      RealVectorStateSpace whose roadmap, A*, HMS and store measure Euclidean joint distance, so a
      wrapping angle would need SO(2) distances in all of them. The cost: a motion from yaw 3.1 to -3.1
      turns the long way (6.2 rad) instead of 0.08 rad. The tank tasks need |yaw| < pi/2.

  Velocity limits (URDF <limit velocity>) and the acceleration/jerk limits in
  uvms_wholebody_joint_limits.yaml (MoveIt joint_limits.yaml format, read by ahmp's trajectory step):
    vehicle_x, vehicle_y 0.5 m/s, heave 0.3 m/s, yaw 0.5 rad/s; accelerations 0.3 m/s^2 (x, y),
    0.3 m/s^2 (heave), 0.5 rad/s^2 (yaw). Basis (plausibility, not a vendor datasheet - none was
    retrievable, see uvms-facts.md section 3): the BlueROV2 Heavy's four vectored horizontal T200
    thrusters at +-45 deg ([BLUE] thruster layout) give about 4 x 0.707 x 40 N = 113 N of surge/sway
    thrust (T200 ~40 N reverse at 16 V, recalled vendor figure, unverified); with 13 kg ([BLUE] mass) and
    roughly as much added mass that is ~4 m/s^2 thrust-limited and a top speed of the order of 1.5 m/s
    (recalled vendor figure, unverified). For manipulation near structure we plan at a third of the top
    speed and under a tenth of the thrust-limited acceleration, leaving thrust for station keeping
    against currents. Heave 0.3 m/s is urdf/uvms.urdf's value. Yaw 0.5 rad/s (~30 deg/s) is typical of
    ArduSub's default pilot yaw rate; the hull's corner (0.367 m from the centre) then moves at 0.18 m/s.
  Efforts (URDF <limit effort>): the thrust available on the axis, N (or N m for yaw): 113 N for x and
    y, 4 vertical T200s x 40 N = 160 N for heave, 113 N x ~0.12 m lever = 14 N m for yaw.
  Units: m, rad, kg.
-->
<robot name="uvms_wholebody">
  <material name="alpha_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="alpha_grey"><color rgba="0.55 0.55 0.55 1"/></material>
  <material name="rov_blue"><color rgba="0.15 0.35 0.75 0.6"/></material>

  <!-- Robot root frame. -->
  <link name="world"/>

  <!-- Vehicle base chain: massless intermediate links (the vehicle's inertia is on vehicle_base_link). -->
  <joint name="vehicle_x" type="prismatic">
    <parent link="world"/>
    <child link="vehicle_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" velocity="0.5" effort="113"/>
  </joint>

  <link name="vehicle_x_link"/>

  <joint name="vehicle_y" type="prismatic">
    <parent link="vehicle_x_link"/>
    <child link="vehicle_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.95" upper="0.95" velocity="0.5" effort="113"/>
  </joint>

  <link name="vehicle_y_link"/>

  <joint name="heave" type="prismatic">
    <parent link="vehicle_y_link"/>
    <child link="vehicle_z_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.6" upper="1.9" velocity="0.3" effort="160"/>
  </joint>

  <link name="vehicle_z_link"/>

  <joint name="yaw" type="revolute">
    <parent link="vehicle_z_link"/>
    <child link="vehicle_base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592654" upper="3.141592654" velocity="0.5" effort="14"/>
  </joint>

  <!--
    BlueROV2 Heavy body, vehicle frame FLU (x forward, y left, z up), origin at the vehicle centre.
    Bounding box 0.457 x 0.575 x 0.254 ([IGN]), i.e. z -0.127..+0.127.
    Collision: (1) the top plate 0.457 x 0.575 x 0.05 at z +0.06 ([BLUE], [UVMS-sim]);
    (2) a hull box for the rest of the frame, thrusters and electronics tubes: x +-0.2285, y +-0.2875,
        z -0.095..+0.127 (0.222 high, centre z 0.016). Its bottom is kept 5 mm above the top of the arm's
        base housing (housing axis at z -0.12, radius 0.02, top at z -0.10), so the hull never touches
        the links rigidly attached to the vehicle.
    Inertial: 13.0 kg, CoM z +0.011, Ixx 0.26, Iyy 0.23, Izz 0.37 ([BLUE], [UVMS-sim]).
  -->
  <link name="vehicle_base_link">
    <inertial>
      <origin xyz="0 0 0.011" rpy="0 0 0"/>
      <mass value="13.0"/>
      <inertia ixx="0.26" ixy="0" ixz="0" iyy="0.23" iyz="0" izz="0.37"/>
    </inertial>
    <visual name="vehicle_plate">
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.457 0.575 0.05"/></geometry>
      <material name="rov_blue"/>
    </visual>
    <collision name="vehicle_plate">
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <geometry><box size="0.457 0.575 0.05"/></geometry>
    </collision>
    <visual name="vehicle_hull">
      <origin xyz="0 0 0.016" rpy="0 0 0"/>
      <geometry><box size="0.457 0.575 0.222"/></geometry>
      <material name="rov_blue"/>
    </visual>
    <collision name="vehicle_hull">
      <origin xyz="0 0 0.016" rpy="0 0 0"/>
      <geometry><box size="0.457 0.575 0.222"/></geometry>
    </collision>
  </link>

  <!-- Arm mount under the vehicle front ([UVMS-sim]). -->
  <joint name="manipulator_mount_joint" type="fixed">
    <parent link="vehicle_base_link"/>
    <child link="manipulator_mount_link"/>
    <origin xyz="0.19 0 -0.12" rpy="0 0 0"/>
  </joint>

  <link name="manipulator_mount_link"/>

  <!-- Arm flipped: roll pi ([UVMS-sim]). -->
  <joint name="manipulator_base_joint" type="fixed">
    <parent link="manipulator_mount_link"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="3.141592654 0 0"/>
  </joint>

  <!-- Arm base frame (the M3-INLINE housing runs along -x from here). -->
  <link name="base_link"/>

  <joint name="base_link_joint" type="fixed">
    <parent link="base_link"/>
    <child link="m3_inline_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- M3-INLINE base housing: tube r 0.02, 0.15 long, along -x. -->
  <link name="m3_inline_link">
    <inertial>
      <origin xyz="-0.075 0 0" rpy="0 1.570796327 0"/>
      <mass value="0.341"/>
      <inertia ixx="6.7348e-04" ixy="0" ixz="0" iyy="6.7348e-04" iyz="0" izz="6.8200e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.075 0 0" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="-0.075 0 0" rpy="0 1.570796327 0"/>
      <geometry><cylinder radius="0.02" length="0.15"/></geometry>
    </collision>
  </link>

  <!--
    Position limits (rad). Sources disagree (see uvms-facts.md section 1a):
      [SDK] e 0..6.3, d 0..3.8, c 0..3.5, b 0..6.2 (loose, round numbers);
      [UVMS-sim] URDF e 0..5.7, d 1.5..3.4, c 0.2..3.4, b 0..5.7 (tuned to its own mount);
      [RDML-alpha]/[RDML-reach] e 0..6.10, d -3.49..3.49 (source comment: "true lower limit is 0.0",
        its ros2_control command range is 0..3.49), c 0..3.22, b 0..3.22.
    We use the RDML numbers (the most recent driver written against the real arm), with the
    true lower limit 0 for d: e 0..6.1, d 0..3.49, c 0.01..3.22, b 0..3.22. The elbow's lower
    limit is 0.01, as in [UVMS-sim]'s ros2_control (0.01 / 3.4): at c = 0 the forearm tube is
    exactly tangent to the upper-arm tube (both 0.040 m, 0.040 m apart), a contact that coal and
    fcl classify differently.
    Some in-limit configurations self-collide (e.g. q = 0: the upper arm folds through the base
    housing and the forearm lies against it; under the BlueROV2 small d also swings the upper arm up
    into the hull); that is left to the collision checker, not encoded in the limits.
    Velocity limits (rad/s): [RDML-reach] ros2_control command ranges, the best stand-in for
    published joint speeds (30 deg/s for e, d, c; 50 deg/s for b). Effort 9 (all URDF sources).
  -->

  <!-- axis_e: base rotate. -->
  <joint name="axis_e" type="revolute">
    <parent link="m3_inline_link"/>
    <child link="m2_1_1_link"/>
    <origin xyz="0 0 0.014" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="6.1" velocity="0.5236" effort="9"/>
  </joint>

  <!-- M2-1-1 rotating base section. -->
  <link name="m2_1_1_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.194"/>
      <inertia ixx="8.9822e-05" ixy="0" ixz="0" iyy="8.9822e-05" iyz="0" izz="3.8800e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.066"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.066"/></geometry>
    </collision>
  </link>

  <!-- axis_d: shoulder pitch. -->
  <joint name="axis_d" type="revolute">
    <parent link="m2_1_1_link"/>
    <child link="m2_joint_link"/>
    <origin xyz="-0.02 0 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="3.49" velocity="0.5236" effort="9"/>
  </joint>

  <!-- M2 upper arm: main tube plus the shoulder and elbow joint housings (along y). -->
  <link name="m2_joint_link">
    <inertial>
      <origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>
      <mass value="0.429"/>
      <inertia ixx="7.9454e-04" ixy="0" ixz="0" iyy="7.9454e-04" iyz="0" izz="8.5800e-05"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.145"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="-0.02 0 -0.0725" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.145"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.04 0 -0.1453" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="-0.04 0 -0.1453" rpy="1.570796327 0 0"/>
      <geometry><cylinder radius="0.02" length="0.04"/></geometry>
    </collision>
  </link>

  <!-- axis_c: elbow pitch. -->
  <joint name="axis_c" type="revolute">
    <parent link="m2_joint_link"/>
    <child link="m2_1_2_link"/>
    <origin xyz="-0.04 0 -0.1453" rpy="0 0 3.141592654"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.01" upper="3.22" velocity="0.5236" effort="9"/>
  </joint>

  <!-- M2-1-3 elbow section. -->
  <link name="m2_1_2_link">
    <inertial>
      <origin xyz="0.02 0 0.0165" rpy="0 0 0"/>
      <mass value="0.115"/>
      <inertia ixx="2.1936e-05" ixy="0" ixz="0" iyy="2.1936e-05" iyz="0" izz="2.3000e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 0.0165" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.033"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="0.02 0 0.0165" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.033"/></geometry>
    </collision>
  </link>

  <!-- axis_b: wrist rotate about the forearm axis. -->
  <joint name="axis_b" type="revolute">
    <parent link="m2_1_2_link"/>
    <child link="m1_link"/>
    <origin xyz="0.02 0 0.033" rpy="0 0 2.094395102"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="3.22" velocity="0.8727" effort="9"/>
  </joint>

  <!-- M1 forearm (RS1-100-101-123). -->
  <link name="m1_link">
    <inertial>
      <origin xyz="0 0 0.054875" rpy="0 0 0"/>
      <mass value="0.333"/>
      <inertia ixx="3.6755e-04" ixy="0" ixz="0" iyy="3.6755e-04" iyz="0" izz="6.6600e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.054875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.10975"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.054875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.10975"/></geometry>
    </collision>
  </link>

  <joint name="jaws_joint" type="fixed">
    <parent link="m1_link"/>
    <child link="jaws_base_link"/>
    <origin xyz="0 0 0.09975" rpy="0 0 0"/>
  </joint>

  <!-- RS1-124 jaw base (standard jaws). No mass figure in the sources: no inertial. -->
  <link name="jaws_base_link">
    <visual>
      <origin xyz="0 0 0.004875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.00975"/></geometry>
      <material name="alpha_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.004875" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.00975"/></geometry>
    </collision>
  </link>

  <!-- Tool centre point, 0.04 m beyond the jaw base ([RDML-reach] orientation, rpy 0). -->
  <joint name="tcp_joint" type="fixed">
    <parent link="jaws_base_link"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
  </joint>

  <link name="tcp"/>

  <!-- Jaw (axis_a, prismatic push rod) is not planned: the fingers are fixed at an opening of 0.25 rad (half of the 0..0.5 rad mimic range), i.e. the mimic revolute joints frozen: rs1_130 about -x, rs1_139 about +x. -->
  <joint name="rs1_130_joint" type="fixed">
    <parent link="jaws_base_link"/>
    <child link="rs1_130_link"/>
    <origin xyz="0 0.0155 0.0069" rpy="-0.25 0 0"/>
  </joint>

  <!-- Finger RS1-130. -->
  <link name="rs1_130_link">
    <visual>
      <origin xyz="0 -0.008 0.045" rpy="0 0 0"/>
      <geometry><box size="0.012 0.03 0.09"/></geometry>
      <material name="alpha_grey"/>
    </visual>
    <collision>
      <origin xyz="0 -0.008 0.045" rpy="0 0 0"/>
      <geometry><box size="0.012 0.03 0.09"/></geometry>
    </collision>
  </link>

  <joint name="rs1_139_joint" type="fixed">
    <parent link="jaws_base_link"/>
    <child link="rs1_139_link"/>
    <origin xyz="0 -0.0155 0.0069" rpy="0.25 0 0"/>
  </joint>

  <!-- Finger RS1-139. -->
  <link name="rs1_139_link">
    <visual>
      <origin xyz="0 0.008 0.045" rpy="0 0 0"/>
      <geometry><box size="0.012 0.03 0.09"/></geometry>
      <material name="alpha_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.008 0.045" rpy="0 0 0"/>
      <geometry><box size="0.012 0.03 0.09"/></geometry>
    </collision>
  </link>
</robot>
