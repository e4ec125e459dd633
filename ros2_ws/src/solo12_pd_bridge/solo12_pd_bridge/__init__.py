"""PD law, safety state machine and PD bridge node; SOLO12 hardware driver on ODRI."""
