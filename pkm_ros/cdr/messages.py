"""The control loop's messages: encoders and decoders."""
from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

from .layouts import _arrays, _floats, _guarded, _LayoutCache, _Layouts, _read_arrays, _stamped
from .plain import _HEADER, _TIME, CdrError, CdrReader, CdrWriter, _sec_nsec

__all__ = ["encode_joint_state", "decode_joint_state", "encode_pose_stamped", "encode_actuator_setpoints",
           "decode_actuator_setpoints", "encode_kinematic_state", "encode_controller_state", "TfMessageEncoder",
           "yaw_quaternion"]


_JOINT_STATE = _Layouts(lambda frame_id, names, n_p, n_v, n_e:
                        _stamped(frame_id).strings(names).f64seq(n_p).f64seq(n_v).f64seq(n_e))


def encode_joint_state(ns: int, names: Sequence[str], position: Sequence[float] = (), velocity: Sequence[float] = (),
                       effort: Sequence[float] = (), frame_id: str = "") -> bytes:
    """sensor_msgs/JointState."""
    p, v, e = _floats(position), _floats(velocity), _floats(effort)
    st, fixed = _JOINT_STATE.get((frame_id, tuple(names), len(p), len(v), len(e)))
    sec, nsec = _sec_nsec(ns)
    # fixed = (frame_id len, bytes, names..., n_p), then n_v and n_e between the arrays
    return st.pack(_HEADER, sec, nsec, *fixed[:-2], *p, fixed[-2], *v, fixed[-1], *e)


_JS_LAYOUTS = _LayoutCache(3)
_SP_LAYOUTS = _LayoutCache(6)

@_guarded
def decode_joint_state(data: bytes | memoryview) -> tuple[int, list[str], np.ndarray, np.ndarray, np.ndarray]:
    """sensor_msgs/JointState -> (stamp ns, names, position, velocity, effort) (arrays are read-only views)."""
    if len(data) < 12 or data[1] != 1:
        raise CdrError("not little-endian plain CDR")
    sec, nsec = _TIME.unpack_from(data, 4)
    hit = _JS_LAYOUTS.lookup(data)
    if hit is not None:
        names, spans = hit
        arrays = _arrays(data, spans)
        if arrays is not None:
            return sec * 1_000_000_000 + nsec, names, arrays[0], arrays[1], arrays[2]
    r = CdrReader(data)
    r.time_ns()
    r.string()
    names = r.strings()
    (p, v, e), spans = _read_arrays(r, 3)
    if r.o == len(data):  # cache exact layouts only (every byte accounted for)
        _JS_LAYOUTS.store(data, spans[0][0], list(names), spans)
    return sec * 1_000_000_000 + nsec, names, p, v, e


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``yaw`` rad about z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


_POSE_STAMPED = _Layouts(lambda frame_id: _stamped(frame_id).f64(7))


def encode_pose_stamped(ns: int, frame_id: str, x: float, y: float, alpha: float) -> bytes:
    """geometry_msgs/PoseStamped of a planar pose (z = 0, rotation alpha about z)."""
    st, fixed = _POSE_STAMPED.get((frame_id,))
    sec, nsec = _sec_nsec(ns)
    # Pose: position (x, y, z), orientation quaternion (x, y, z, w)
    return st.pack(_HEADER, sec, nsec, *fixed, x, y, 0.0, *yaw_quaternion(alpha))


_SETPOINTS = _Layouts(lambda frame_id, names, *n: _stamped(frame_id).add("B", 1, 1).strings(names).f64seq(n[0])
                      .f64seq(n[1]).f64seq(n[2]).f64seq(n[3]).f64seq(n[4]).f64seq(n[5]))


def encode_actuator_setpoints(ns: int, status: int, names: Sequence[str], position, velocity, acceleration,
                              q, qd, qdd, frame_id: str = "") -> bytes:
    """pkm_msgs/ActuatorSetpoints."""
    a = [_floats(v) for v in (position, velocity, acceleration, q, qd, qdd)]
    st, fixed = _SETPOINTS.get((frame_id, tuple(names), *map(len, a)))
    sec, nsec = _sec_nsec(ns)
    f, c = fixed[:2], fixed[-6:]  # frame_id; the six counts (the names between them)
    return st.pack(_HEADER, sec, nsec, *f, status, *fixed[2:-6], c[0], *a[0], c[1], *a[1], c[2], *a[2],
                   c[3], *a[3], c[4], *a[4], c[5], *a[5])


@_guarded
def decode_actuator_setpoints(data: bytes | memoryview):
    """pkm_msgs/ActuatorSetpoints -> (stamp ns, status, names, position, velocity, acceleration, q, qd, qdd)."""
    if len(data) < 12 or data[1] != 1:
        raise CdrError("not little-endian plain CDR")
    sec, nsec = _TIME.unpack_from(data, 4)
    hit = _SP_LAYOUTS.lookup(data)
    if hit is not None:
        (status, names), spans = hit
        arrays = _arrays(data, spans)
        if arrays is not None:
            return (sec * 1_000_000_000 + nsec, status, names, *arrays)
    r = CdrReader(data)
    r.time_ns()
    r.string()
    status = r.u8()
    names = r.strings()
    arrays, spans = _read_arrays(r, 6)
    if r.o == len(data):
        _SP_LAYOUTS.store(data, spans[0][0], (status, list(names)), spans)
    return (sec * 1_000_000_000 + nsec, status, names, *arrays)


_KINEMATIC_STATE = _Layouts(lambda frame_id, measure, n_sv, n_zeta: _stamped(frame_id).f64(2).string(measure)
                            .f64().f64seq(n_sv).add("B", 1, 1).f64(4).f64seq(n_zeta))


def encode_kinematic_state(ns: int, frame_id: str, det_a: float, margin: float, measure: str, type1: float,
                           sv: Sequence[float], classification: int, th2: float, th1: float, residual: float,
                           vresidual: float, zeta: Sequence[float]) -> bytes:
    """pkm_msgs/KinematicState."""
    s, z = _floats(sv), _floats(zeta)
    st, (fl, fb, ml, mb, n_s, n_z) = _KINEMATIC_STATE.get((frame_id, measure, len(s), len(z)))
    sec, nsec = _sec_nsec(ns)
    return st.pack(_HEADER, sec, nsec, fl, fb, det_a, margin, ml, mb, type1, n_s, *s, classification, th2, th1,
                   residual, vresidual, n_z, *z)


_CONTROLLER_STATE = _Layouts(lambda frame_id, names, n_sat, *n: _stamped(frame_id).time().add("B", 1, 1)
                             .strings(names).f64seq(n[0]).f64seq(n[1]).f64seq(n[2]).f64seq(n[3]).f64seq(n[4])
                             .f64seq(n[5]).f64seq(n[6]).f64seq(n[7]).u32(n_sat).add(f"{n_sat}B", n_sat, 1)
                             .add("B", 1, 1))


def encode_controller_state(ns: int, setpoint_ns: int, setpoint_status: int, names: Sequence[str],
                            arrays: Sequence[Sequence[float]], saturated: Sequence[bool], feedforward_ok: bool,
                            frame_id: str = "") -> bytes:
    """pkm_msgs/ControllerState; ``arrays`` = (setpoint, measured, error, p, i, d, feedforward, output)."""
    a = [_floats(v) for v in arrays]
    if len(a) != 8:
        raise ValueError(f"encode_controller_state: arrays must hold 8 sequences, got {len(a)}")
    sat = [1 if v else 0 for v in saturated]
    st, fixed = _CONTROLLER_STATE.get((frame_id, tuple(names), len(sat), *map(len, a)))
    sec, nsec = _sec_nsec(ns)
    ssec, snsec = _sec_nsec(setpoint_ns)
    c = fixed[-9:]  # the eight counts, then the count of saturated
    return st.pack(_HEADER, sec, nsec, *fixed[:2], ssec, snsec, setpoint_status, *fixed[2:-9],
                   c[0], *a[0], c[1], *a[1], c[2], *a[2], c[3], *a[3], c[4], *a[4], c[5], *a[5], c[6], *a[6],
                   c[7], *a[7], c[8], *sat, 1 if feedforward_ok else 0)


_POSE7 = struct.Struct("<7d")


class TfMessageEncoder:
    """tf2_msgs/TFMessage of planar transforms from one parent frame to fixed child frames.

    The frame names never change, so the bytes are laid out once (a template) and each
    message only writes the stamp and the 7 numbers of each transform into their places:
    translation (x, y, 0), rotation (0, 0, sin(yaw/2), cos(yaw/2)).
    """

    __slots__ = ("children", "_template", "_stamps", "_values")

    def __init__(self, parent: str, children: Sequence[str]) -> None:
        self.children = tuple(children)
        w = CdrWriter()
        w.u32(len(self.children))
        stamps, values = [], []
        for child in self.children:  # geometry_msgs/TransformStamped
            w._pad(4)
            stamps.append(4 + w.o)  # + the encapsulation header
            w.time(0)
            w.string(parent)
            w.string(child)
            w._pad(8)
            values.append(4 + w.o)
            w.parts.append(bytes(56))
            w.o += 56
        self._template = w.getvalue()
        self._stamps = tuple(stamps)
        self._values = tuple(values)

    def encode(self, ns: int, xy: Sequence[Sequence[float]], yaw: Sequence[float]) -> bytes:
        """The message stamped ``ns`` with child i at (xy[i][0], xy[i][1]) m rotated by yaw[i] rad about z."""
        buf = bytearray(self._template)
        sec, nsec = _sec_nsec(ns)
        for s, v, (x, y), a in zip(self._stamps, self._values, xy, yaw):
            _TIME.pack_into(buf, s, sec, nsec)
            _POSE7.pack_into(buf, v, x, y, 0.0, *yaw_quaternion(a))
        return bytes(buf)
