"""SOLO12 hardware driver: hardware_node, its loop and config, the ODRI adapter and the PyBullet one."""
