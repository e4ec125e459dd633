# Table IV row "Planar Terrain": one obstacle-free stretch, 20 s.
name: planar
description: Planar terrain, 6 m walk on level ground.
width_m: 4.0
cell_size_m: 0.05  # the training grid; risers and obstacles are boxes (courses.py, reports/courses.md)
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 7.0, y_m: 0.0, radius_m: 0.75}
time_limit_s: 20.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 8.0}
