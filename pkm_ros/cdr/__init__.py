"""Plain CDR (XCDR1, little endian) for the control-loop messages, without rclpy: the reader and
writer (:mod:`.plain`), the message layouts (:mod:`.layouts`) and the messages (:mod:`.messages`).

The nodes publish serialized bytes (``publisher.publish(bytes)``) and take raw bytes
(``raw=True`` subscriptions) on the hot path: the generated Python message classes
convert every field through Python on each publish and take, while this packs the few
numbers in one pass.  The middleware sees the
same bytes either way; ``tests/ros/test_cdr.py`` checks every encoder against rosidl's own
deserializer and every decoder against its serializer.

Format (what rmw_fastrtps writes): a 4-byte encapsulation header ``00 01 00 00``
(CDR, little endian), then the fields in order, each primitive aligned to its size
relative to the start of the payload (after the header); strings as uint32 length
(with the terminating NUL) + bytes + NUL; sequences as uint32 count + elements.
"""
from __future__ import annotations

from .messages import (TfMessageEncoder, decode_actuator_setpoints, decode_joint_state, encode_actuator_setpoints,
                       encode_controller_state, encode_joint_state, encode_kinematic_state, encode_pose_stamped,
                       yaw_quaternion)
from .plain import CdrError, CdrReader, CdrWriter, decode_clock_ns, encode_clock, stamp_of

__all__ = [
    "CdrWriter", "CdrReader", "CdrError",
    "encode_clock", "decode_clock_ns", "encode_joint_state", "decode_joint_state", "encode_pose_stamped",
    "encode_actuator_setpoints", "decode_actuator_setpoints", "encode_kinematic_state",
    "encode_controller_state", "stamp_of", "TfMessageEncoder", "yaw_quaternion",
]
