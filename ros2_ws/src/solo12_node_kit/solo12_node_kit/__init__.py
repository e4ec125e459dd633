"""What every node of the SOLO12 stack is built with; the lowest package, it imports none of ours.

- executor: run_node (a node's main(): start-up rules, exit codes) and the EventsExecutor spin
- stop_signals: SIGINT/SIGTERM as a stop flag whatever the inherited dispositions (ROS-free)
- params: declare_param (typed, integers for floats, one-line ParameterError)
- qos: the QoS of every topic of docs/interfaces.md
- realtime: SCHED_FIFO for a control thread (ROS-free)
- rate_loop, loop_stats: the fixed-rate loop thread and its timing statistics (ROS-free)
"""
