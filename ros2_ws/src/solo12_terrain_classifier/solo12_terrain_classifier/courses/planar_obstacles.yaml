# Table IV row "Planar with Random Obstacles": boxes 2.5-5 cm tall, 0.1-0.4 m wide, 20 s.
name: planar_obstacles
description: Planar terrain with random box obstacles up to 5 cm over 4 m.
width_m: 4.0
cell_size_m: 0.05  # the training grid; risers and obstacles are boxes (courses.py, reports/courses.md)
seed: 11
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 7.0, y_m: 0.0, radius_m: 0.75}
time_limit_s: 20.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: obstacles, length_m: 4.0, max_height_m: 0.05, min_size_m: 0.1, max_size_m: 0.4, per_m2: 1.5}
  - {type: flat, length_m: 2.0}
