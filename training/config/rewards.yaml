# Reward scales of the adaptive rewards (paper code: sandorfelber/legged_gym,
# legged_gym/envs/solo12/solo12_config.py, rewards.scales). total = sum(scale * term * dt).
# `reward_*` terms take scales >= 0, `cost_*` terms scales <= 0 (checked when loaded).
# `default` must name every term in training/reward_terms.py; the per-class tables list only what
# differs from `default` and are chosen per env, per step, by the terrain classifier's class for
# that env's height map.
default:
  reward_tracking_lin_vel: 10.0
  reward_tracking_ang_vel: 6.0
  cost_foot_clearance: -25.0
  cost_foot_clearance_tunnel_bridge: 0.0
  cost_foot_slip: -2.0
  cost_pitch: -4.0
  cost_roll: -2.0
  reward_roll_in_tunnel: 0.0
  reward_roll_on_bridge: 0.0
  cost_vel_z: -2.0
  cost_joint_pose: -0.5
  cost_power_loss: -0.1
  cost_smoothness_1: -2.5
  cost_smoothness_2: -1.5
  cost_collision: -1.0
  cost_collision_tunnel: 0.0
  cost_base_height: -2.0
  cost_termination: -0.25
  cost_torque_limits: -0.9
  cost_torques: -7.5e-6
  reward_lin_vel_x_in_tunnel_bridge: 0.0
  # Not in the paper code: off here, switched on by the CPU tasks (training/tasks.py).
  reward_feet_air_time: 0.0
  # Not in the paper code: off here, switched on by the *_stumble tasks (tasks.py).
  cost_stumble: 0.0

classes:
  # Narrow radial corridor between walls: lean, let the legs brush the walls, lower clearance.
  trench:
    cost_foot_clearance: 0.0
    cost_foot_clearance_tunnel_bridge: -5.0
    cost_roll: 0.0
    reward_roll_in_tunnel: 0.03
    cost_collision: 0.0
    cost_collision_tunnel: -0.02
  # Narrow raised path: lower clearance target weight, tolerate sway.
  bridge:
    cost_foot_clearance: 0.0
    cost_foot_clearance_tunnel_bridge: -5.0
    cost_roll: 0.0
    reward_roll_on_bridge: 0.3
