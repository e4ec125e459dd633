"""Training sidecar: MuJoCo vectorised SOLO12 env, adaptive rewards, curricula, PPO (rsl_rl), export,
the terrain classifier's training (train_classifier). Evaluation lives in evaluation/.

Imports the shared ROS-free modules (robot constants, observation spec, terrain, classifier, bundle
writer) so that training and deployment build the same observation from the same state.
"""
