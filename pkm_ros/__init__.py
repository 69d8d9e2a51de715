"""The rclpy layer shared by the three nodes and the ``pkm`` tools (ROS package redundant_pkm), one
module a job:

* :mod:`.interfaces`: topic, service and action names, types and QoS (one table each);
* :mod:`.stamps`: stamps as integer nanoseconds, the housekeeping timers' wall clock;
* :mod:`.param_spec` (no rclpy): a parameter as data; :mod:`.parameters`: declaration, checks,
  conversions and the one set-parameters callback;
* :mod:`.deferred_replies`: service answers and action results sent later;
* :mod:`.diagnostics`: log lines by severity, ``/diagnostics`` messages;
* :mod:`.wait_set_node`: the node class with per-period subscriptions; :mod:`.wait_set_loop`:
  the loop that serves them from one rcl wait set; :mod:`.realtime`: SCHED_FIFO;
* :mod:`.ros_args` (no rclpy): the ``--ros-args`` of a command line; :mod:`.node_main`: the
  process ``main``; :mod:`.parent_death` (no rclpy): stop with the launcher;
* :mod:`.cdr` (numpy only): the hand-written CDR of the per-period messages; :mod:`.names`
  (no rclpy): namespaces and remaps; :mod:`.live_nodes`, :mod:`.service_call`;
* :mod:`.colours` (no rclpy): the colour map of the type-II margin (RViz markers, the GIF).

This ``__init__`` imports none of them, so the modules without rclpy stay importable without
it (the launch file uses ``names``).
"""
