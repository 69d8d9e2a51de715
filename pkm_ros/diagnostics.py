"""A node's status: its log line at a severity and its diagnostic_msgs/DiagnosticArray."""
from __future__ import annotations

from typing import Any

from rclpy.node import Node

from .stamps import set_stamp

__all__ = ["log_at", "diagnostic_array"]


def log_at(logger: Any, level: int, message: str) -> None:
    """Log at 0 info, 1 warning, 2 error (one call site per severity, as rclpy requires)."""
    if level <= 0:
        logger.info(message)
    elif level == 1:
        logger.warning(message)
    else:
        logger.error(message)


def diagnostic_array(node: Node, level: int, message: str, values: dict[str, Any] | None = None,
                     stamp_ns_: int | None = None) -> Any:
    """A diagnostic_msgs/DiagnosticArray with one status named after the node.

    ``level``: 0 OK, 1 WARN, 2 ERROR (diagnostic_msgs/DiagnosticStatus); ``stamp_ns_`` the
    sim time (ns) the status refers to (default: the node clock).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    if stamp_ns_ is None:
        arr.header.stamp = node.get_clock().now().to_msg()
    else:
        set_stamp(arr.header.stamp, stamp_ns_)
    st = DiagnosticStatus(level=bytes([int(level)]), name=node.get_fully_qualified_name(), message=message,
                          hardware_id="redundant_pkm")
    st.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
    arr.status = [st]
    return arr
