"""Keyboard teleop for SOLO12 (ROS-free cores: key_mapper, command_ranges, terminal_keys)."""
