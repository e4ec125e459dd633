# Table IV row "All Continuously": obstacles, gravel, ramps, stairs, trench and bridge
# in one run, 2 min.
name: all
description: Every evaluation obstacle in one continuous course (obstacles, gravel, ramps, stairs, trench, bridge).
width_m: 4.0
seed: 13
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 30.0, y_m: 0.0, radius_m: 0.5}
time_limit_s: 120.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: obstacles, length_m: 3.0, max_height_m: 0.05, min_size_m: 0.1, max_size_m: 0.4, per_m2: 1.5}
  - {type: flat, length_m: 1.0}
  - {type: rough, length_m: 3.0, amplitude_m: 0.02, grid_m: 0.1}
  - {type: flat, length_m: 1.0}
  - {type: incline, length_m: 2.0, slope: 0.15}
  - {type: flat, length_m: 1.0}
  - {type: incline, length_m: 2.0, slope: -0.15}
  - {type: flat, length_m: 1.0}
  - {type: stairs, length_m: 1.5, step_height_m: 0.05, step_width_m: 0.3}
  - {type: flat, length_m: 1.0}
  - {type: stairs, length_m: 1.5, step_height_m: -0.05, step_width_m: 0.3}
  - {type: flat, length_m: 1.5}
  - {type: trench, length_m: 3.0, width_m: 0.22, wall_height_m: 0.8}
  - {type: flat, length_m: 1.5}
  - {type: bridge, length_m: 3.0, width_m: 0.42, drop_m: 2.0}
  - {type: flat, length_m: 2.0}
