"""PyBullet simulation of SOLO12 on generated terrain and courses: sim_node, bringup, launch file."""
