"""Safety state machine, PD bridge node, the /joint_commands codec and command acceptance."""
