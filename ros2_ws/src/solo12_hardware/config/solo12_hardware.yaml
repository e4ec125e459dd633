# SOLO12 hardware driver (hardware_node) configuration: a standard SOLO12 on an
# ODRI master board, wired to the control PC over Ethernet.
#
# Loaded strictly by solo12_hardware.hardware_config: unknown or missing keys
# fail with a one-line reason. Joint-order lists follow
# FL_HAA, FL_HFE, FL_KFE, FR_..., HL_..., HR_... (solo12_description.constants).
# The mapping keys mean what they mean in odri_control_interface's robot YAML,
# so values measured with the ODRI tools carry over:
#   q_joint[j] = polarity[j] * q_motor[motor_numbers[j]] + position_offsets_rad[j]
# Joint position limits, gear ratio (9) and torque constant (0.025 N m/A) come
# from solo12_description.constants, not from here.

robot:
  # Network interface the master board is plugged into (`ip link` lists them).
  # Raw Ethernet needs root or CAP_NET_RAW on the Python interpreter:
  #   sudo setcap cap_net_raw+ep $(readlink -f .venv/bin/python)
  interface: enp3s0
  # Motor (master-board numbering) that drives each joint: the standard SOLO12
  # micro-driver stack assignment (ODRI demos/config_solo12.yaml).
  motor_numbers: [0, 3, 2, 1, 5, 4, 6, 9, 8, 7, 11, 10]
  # Joints whose positive direction is opposite to their motor's, as assembled.
  reverse_polarities: [
    true, false, true, true, false, false,
    true, false, true, true, false, false
  ]
  # Current saturation in the drivers (A): 8.5 A x 0.025 N m/A x 9 = 1.91 N m,
  # the 1.9 N m torque limit the policy was trained with (hardware peak 12 A).
  max_current_a: 8.5
  # |joint velocity| above this puts the robot in safety mode (rad/s).
  max_joint_velocity_rad_s: 80.0
  # Damping of the safety mode (N m s/rad): zero command plus this kd.
  safety_damping_nm_s_per_rad: 0.2
  # IMU axes -> body axes (ODRI convention: 1-based, signed). Identity on SOLO12.
  imu_rotate_vector: [1, 2, 3]
  imu_orientation_vector: [1, 2, 3, 4]

calibration:
  # Joint angle (rad) at which each joint's encoder index lies; within +-2 pi/9
  # (the index repeats every 2 pi/9 of joint travel).
  # PER ROBOT: these are the ODRI demo robot's values, yours differ. Measure
  # them (docs/real_robot.md, "Measuring the offsets") and then set
  # offsets_measured: true. Until then hardware_node publishes joint states but
  # keeps torque off.
  position_offsets_rad: [
    0.184, -0.370, -0.005, -0.150,
    0.000,  0.310,  0.165,  0.150,
    0.365,  0.202, -0.175, -0.175
  ]
  offsets_measured: false
  # Index search per joint: AUTO (from the offset), POS, NEG or ALT (back and forth).
  search_methods: [AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO, AUTO]
  # Search order: HFE and KFE first (step 0), then the legs fold up to
  # calib_pos_rad while the HAA search (step 1), so nothing hits the ground.
  calib_order: [1, 0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0]
  calib_pos_rad: [0.0, 1.2, -2.4, 0.0, 1.2, -2.4, 0.0, -1.2, 2.4, 0.0, -1.2, 2.4]
  # PD gains and sine period of the search motion.
  kp_nm_per_rad: 5.0
  kd_nm_s_per_rad: 0.1
  search_period_s: 1.0
  # Give up (and stay torque-off) if the indices are not all found in this time.
  timeout_s: 30.0

watchdogs:
  # No /joint_commands for longer than this, once they flowed: safety mode (latched).
  command_timeout_s: 0.05
  # No acknowledgement from the master board within this: exit with the reason.
  connect_timeout_s: 2.0
  # Drivers not all enabled and ready within this: exit with the reason.
  ready_timeout_s: 5.0
