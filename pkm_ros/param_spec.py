"""A node parameter as data (ROS-free): name, default, description with its unit, range or choices.

The nodes' parameter tables are lists of :class:`ParamSpec`; :mod:`pkm_ros.parameters` declares
them on a node (with a ParameterDescriptor ROS enforces) and checks every change against them.
Tools read the same tables (``pkm launch --set``, the parameter reference of docs/ros.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["ParamSpec", "REALTIME_PRIORITY"]


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default, description (with its unit), optional range/choices.

    ``lo``/``hi`` give a FloatingPointRange (float) or IntegerRange (int) that ROS itself
    enforces; ``choices`` is checked by :func:`pkm_ros.parameters.check_parameter`; ``ptype`` (an
    rcl_interfaces/ParameterType value) is needed only when the default is an empty list or
    None (e.g. ``ParameterType.PARAMETER_DOUBLE_ARRAY``).
    ``dynamic``: may change while running (otherwise read-only after start).
    ``names_file``: the value names a file or folder the node reads or writes; such a parameter
    is never dynamic, so no peer on the domain chooses what a node reads or writes (rclpy
    refuses the set: "Trying to set a read-only parameter"; docs/security.md).
    """

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    ptype: int | None = None
    dynamic: bool = False
    length: int | None = None  #: required array length, if any
    finite: bool = True
    names_file: bool = False

    def __post_init__(self) -> None:
        if self.names_file and self.dynamic:
            raise AssertionError(f"ParamSpec {self.name}: a parameter naming a file or folder must be read-only")


#: The SCHED_FIFO priority of a wait-set loop (simulator, controller): shared by the nodes that have one.
REALTIME_PRIORITY = ParamSpec(
    "realtime_priority", 0, "SCHED_FIFO priority (1-99) of the fast loop's thread (the executor thread gets one "
    "less); 0 = normal scheduling. Needs root, CAP_SYS_NICE or an rtprio limit; refused, the node warns and runs on",
    lo=0, hi=99)
