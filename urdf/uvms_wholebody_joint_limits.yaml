# Acceleration and jerk limits of urdf/uvms_wholebody.urdf, in MoveIt's joint_limits.yaml format
# (velocity limits are the URDF's). Read by ahmp's trajectory step (`ahmp plan --trajectory`) for the
# joints listed; --accel/--jerk override them. Units: m/s^2, m/s^3 (prismatic), rad/s^2, rad/s^3.
# Vehicle: see the header of uvms_wholebody.urdf (planning limits well under the BlueROV2 Heavy's
# thrust-limited ~4 m/s^2, leaving thrust for station keeping). Arm: 1.0 rad/s^2 and 5 rad/s^3,
# ahmp's defaults (under [RDML-alpha]'s MoveIt max acceleration 2.0, uvms-facts.md section 1b).
joint_limits:
  vehicle_x: {has_acceleration_limits: true, max_acceleration: 0.3, has_jerk_limits: true, max_jerk: 1.0}
  vehicle_y: {has_acceleration_limits: true, max_acceleration: 0.3, has_jerk_limits: true, max_jerk: 1.0}
  heave: {has_acceleration_limits: true, max_acceleration: 0.3, has_jerk_limits: true, max_jerk: 1.0}
  yaw: {has_acceleration_limits: true, max_acceleration: 0.5, has_jerk_limits: true, max_jerk: 2.0}
  axis_e: {has_acceleration_limits: true, max_acceleration: 1.0, has_jerk_limits: true, max_jerk: 5.0}
  axis_d: {has_acceleration_limits: true, max_acceleration: 1.0, has_jerk_limits: true, max_jerk: 5.0}
  axis_c: {has_acceleration_limits: true, max_acceleration: 1.0, has_jerk_limits: true, max_jerk: 5.0}
  axis_b: {has_acceleration_limits: true, max_acceleration: 1.0, has_jerk_limits: true, max_jerk: 5.0}
