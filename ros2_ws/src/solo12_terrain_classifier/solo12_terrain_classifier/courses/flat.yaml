# Level ground for the demo and smoke tests: 20 m x 8 m, nothing to trip on.
name: flat
description: Level ground, 20 m x 8 m (demo course).
width_m: 8.0
cell_size_m: 0.05  # the training grid; risers and obstacles are boxes (courses.py, reports/courses.md)
start_pose: {x_m: 2.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 18.0, y_m: 0.0, radius_m: 1.0}
time_limit_s: 60.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 20.0}
