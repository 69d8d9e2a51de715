"""SCHED_FIFO for the thread of a wait-set loop and its executor thread."""
from __future__ import annotations

import os

from rclpy.node import Node

__all__ = ["REALTIME_SWITCH_INTERVAL", "set_realtime_priority"]

#: s, the GIL switch interval of a process whose wait-set loop runs under SCHED_FIFO (default 5 ms).
REALTIME_SWITCH_INTERVAL = 1e-4


def set_realtime_priority(node: Node, priority: int, what: str) -> bool:
    """SCHED_FIFO ``priority`` (1-99) for the calling thread; 0 leaves it alone.  Refused (no
    privilege: root, CAP_SYS_NICE or an rtprio limit, as for ros2_control's realtime loop), it
    warns once and runs on with normal scheduling.  True if the thread now runs under FIFO."""
    if priority <= 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, AttributeError) as exc:
        node.get_logger().warning(f"realtime_priority {priority}: SCHED_FIFO refused for the {what} ({exc}); "
                                  "running with normal scheduling (grant an rtprio limit to use it)")
        return False
    return True
