"""The rclpy layer shared by the three nodes and the ``pkm`` tools (ROS package redundant_pkm).

:mod:`.common` (imports rclpy): topic and service names, QoS, stamps, parameter specs and
callbacks, diagnostics, the spin loops.  :mod:`.cdr` (numpy only): the hand-written CDR of
the per-period messages.  :mod:`.names` (no rclpy): namespaces and the remaps of a
namespaced node set.  This ``__init__`` imports none of them, so ``pkm_ros.names`` and
``pkm_ros.cdr`` stay importable without rclpy (the launch file uses ``names``).
"""
