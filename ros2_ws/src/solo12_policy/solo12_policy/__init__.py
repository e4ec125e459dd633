"""Observation spec, policy bundle loader and the 100 Hz policy node for SOLO12."""
