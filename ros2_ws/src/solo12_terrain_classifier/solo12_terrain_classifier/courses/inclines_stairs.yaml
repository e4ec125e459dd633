# Table IV row "Inclined Terrain & Stairs": a 0.15 ramp up and down, then 5 steps of
# 5 cm up and down (two obstacles: 2 x 20 s).
name: inclines_stairs
description: Ramp up and down (slope 0.15, 0.3 m rise), then stairs up and down (5 x 0.05 m, 0.3 m treads).
width_m: 4.0
cell_size_m: 0.05  # the training grid; risers and obstacles are boxes (courses.py, reports/courses.md)
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 13.0, y_m: 0.0, radius_m: 0.75}
time_limit_s: 40.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: incline, length_m: 2.0, slope: 0.15}
  - {type: flat, length_m: 1.0}
  - {type: incline, length_m: 2.0, slope: -0.15}
  - {type: flat, length_m: 1.0}
  - {type: stairs, length_m: 1.5, step_height_m: 0.05, step_width_m: 0.3}
  - {type: flat, length_m: 1.0}
  - {type: stairs, length_m: 1.5, step_height_m: -0.05, step_width_m: 0.3}
  - {type: flat, length_m: 2.0}
