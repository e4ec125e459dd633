"""Evaluation: Table IV / Table VI / Fig. 5 harness (scores any policy bundle the paper's way), and the
MuJoCo checks on flat ground (eval_mujoco) and on the training matrix (eval_terrain)."""
