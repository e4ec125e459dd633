"""SOLO12 robot model generated from example-robot-data for MuJoCo and PyBullet.

Also the robot constants every other package and training/ import.
"""
