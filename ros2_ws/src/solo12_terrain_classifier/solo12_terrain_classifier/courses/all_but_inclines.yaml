# Table IV row "All but Inclines/Stairs Continuously": planar, obstacles, trench (0.32 m of
# floor) and bridge (0.42 m top) in one run, 2 min.
# Why not the paper's 0.22 m trench: `make measure-widths` (python -m solo12_description.measure
# --widths) prints, on the collision model the engines load, base_width_m=0.219
# thighs_min_apart_m=0.255 legs_haa0_apart_m=0.326 stance_feet_apart_m=0.417: 0.22 m is the base
# box alone, and the thighs do not fit even with HAA turned in until the legs meet under the body.
# The paper also calls SOLO12 0.3 m wide, and its training code keeps 3 cells either side of the
# trench axis at 0.05 m (~0.30 m of floor). 0.32 m samples to exactly that grid (7 floor
# vertices, |y| <= 0.15 m) with the wall faces 1 cm beyond; the bridge's 0.42 m top is about the
# standing feet's 0.417 m. Walls and deck are boxes with vertical faces at +-0.16 m and +-0.21 m
# (courses.py); cells 0.05 m, the training grid (smaller ones trap MuJoCo's feet). See
# reports/courses.md.
name: all_but_inclines
description: Planar, random obstacles, trench (0.32 m) and bridge (0.42 m) in one continuous course.
width_m: 4.0
cell_size_m: 0.05  # the training grid; risers and obstacles are boxes (courses.py, reports/courses.md)
seed: 12
start_pose: {x_m: 1.0, y_m: 0.0, yaw_rad: 0.0}
goal: {x_m: 16.0, y_m: 0.0, radius_m: 0.5}
time_limit_s: 120.0
command: {vx_mps: 0.5, vy_mps: 0.0, yaw_rate_radps: 0.0}
segments:
  - {type: flat, length_m: 2.0}
  - {type: obstacles, length_m: 4.0, max_height_m: 0.05, min_size_m: 0.1, max_size_m: 0.4, per_m2: 1.5}
  - {type: flat, length_m: 1.5}
  - {type: trench, length_m: 3.0, width_m: 0.32, wall_height_m: 0.8}
  - {type: flat, length_m: 1.5}
  - {type: bridge, length_m: 3.0, width_m: 0.42, drop_m: 2.0}
  - {type: flat, length_m: 2.0}
