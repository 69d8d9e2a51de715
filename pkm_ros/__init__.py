"""The rclpy layer shared by the three nodes and the ``pkm`` tools (ROS package redundant_pkm).

:mod:`.common` (imports rclpy): topic and service names, QoS, stamps, parameter specs and
the one set-parameters callback, diagnostics, the spin loops.  :mod:`.lockstep` (no
rclpy): the stamp rules of the control loop (pairing, a repeated stamp, a stamp going
back).  :mod:`.cdr` (numpy only): the hand-written CDR of the per-period messages.
:mod:`.names` (no rclpy): namespaces and the remaps of a namespaced node set.  This
``__init__`` imports none of them, so ``pkm_ros.names``, ``pkm_ros.lockstep`` and
``pkm_ros.cdr`` stay importable without rclpy (the launch file uses ``names``).
"""
