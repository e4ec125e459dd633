# Table IV row "Trench/Bridge": a 0.22 m wide trench between 0.8 m walls (paper's
# simulation width), then a 0.42 m wide bridge over a 2 m drop (two obstacles: 2 x 20 s).
name: trench_bridge
description: Trench 0.22 m wide, 3 m long, 0.8 m walls; then bridge 0.42 m wide, 3 m long, 2 m drop.
width_m: 4.0
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 10.5, y_m: 0.0, radius_m: 0.5}
time_limit_s: 40.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: trench, length_m: 3.0, width_m: 0.22, wall_height_m: 0.8}
  - {type: flat, length_m: 1.5}
  - {type: bridge, length_m: 3.0, width_m: 0.42, drop_m: 2.0}
  - {type: flat, length_m: 2.0}
