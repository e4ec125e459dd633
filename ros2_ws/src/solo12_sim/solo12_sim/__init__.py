"""PyBullet simulation node for SOLO12 on generated terrain and evaluation courses, bringup launcher and launch file."""
