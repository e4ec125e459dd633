"""SOLO12 robot model generated from example-robot-data for MuJoCo and PyBullet, and the robot constants every other package imports."""
