<?xml version="1.0"?>
<!--
  Reach Alpha 5 (4 planned DOF: axis_e, axis_d, axis_c, axis_b) on a fixed base.
  Root link: base_link. Jaws fixed.
  Written for ahmp_ompl from the numbers in uvms-facts.md (kinematic facts gathered from public robot
  descriptions). This is NOT a copy of any vendor xacro; no vendor meshes are used or needed:
  every visual and collision shape is a primitive (Reach modules are 0.040 m diameter tubes, r = 0.020).
  Units: m, rad, kg.
-->
<robot name="alpha5">
  <material name="alpha_black"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="alpha_grey"><color rgba="0.55 0.55 0.55 1"/></material>
  <material name="rov_blue"><color rgba="0.15 0.35 0.75 0.6"/></material>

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
