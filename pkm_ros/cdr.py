"""Plain CDR (XCDR1, little endian) for the control-loop messages, without rclpy.

The nodes publish serialized bytes (``publisher.publish(bytes)``) and take raw bytes
(``raw=True`` subscriptions) on the hot path: the generated Python message classes
convert every field through Python on each publish and take, while this packs the few
numbers in one pass.  The middleware sees the
same bytes either way; ``tests/test_cdr.py`` checks every encoder against rosidl's own
deserializer and every decoder against its serializer.

Format (what rmw_fastrtps writes): a 4-byte encapsulation header ``00 01 00 00``
(CDR, little endian), then the fields in order, each primitive aligned to its size
relative to the start of the payload (after the header); strings as uint32 length
(with the terminating NUL) + bytes + NUL; sequences as uint32 count + elements.
"""
from __future__ import annotations

import math
import struct
from typing import Any, Sequence

import numpy as np

__all__ = [
    "CdrWriter", "CdrReader", "CdrError",
    "encode_clock", "decode_clock_ns", "encode_joint_state", "decode_joint_state", "encode_pose_stamped",
    "encode_actuator_setpoints", "decode_actuator_setpoints", "encode_kinematic_state",
    "encode_controller_state", "stamp_of", "TfMessageEncoder", "yaw_quaternion",
]

_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_F64 = struct.Struct("<d")
_TIME = struct.Struct("<iI")
_ZEROS = bytes(8)


def _sec_nsec(ns: int) -> tuple[int, int]:
    """builtin_interfaces/Time (sec, nanosec) of integer nanoseconds."""
    return divmod(int(ns), 1_000_000_000)


class CdrError(ValueError):
    """Bytes that are not little-endian plain CDR of the expected type."""


class CdrWriter:
    """Append fields in declaration order; :meth:`getvalue` gives the serialized message."""

    __slots__ = ("parts", "o")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER]
        self.o = 0  # payload offset (alignment is relative to the payload start)

    def _pad(self, n: int) -> None:
        p = -self.o % n
        if p:
            self.parts.append(_ZEROS[:p])
            self.o += p

    def u8(self, v: int) -> None:
        self.parts.append(bytes((v & 0xFF,)))
        self.o += 1

    def u32(self, v: int) -> None:
        self._pad(4)
        self.parts.append(_U32.pack(v))
        self.o += 4

    def time(self, ns: int) -> None:
        """builtin_interfaces/Time from integer nanoseconds."""
        sec, nsec = _sec_nsec(ns)
        self._pad(4)
        self.parts.append(_TIME.pack(sec, nsec))
        self.o += 8

    def f64(self, v: float) -> None:
        self._pad(8)
        self.parts.append(_F64.pack(v))
        self.o += 8

    def string(self, s: str) -> None:
        b = s.encode() + b"\x00"
        self.u32(len(b))
        self.parts.append(b)
        self.o += len(b)

    def strings(self, items: Sequence[str]) -> None:
        self.u32(len(items))
        for s in items:
            self.string(s)

    def f64seq(self, a: np.ndarray | Sequence[float]) -> None:
        b = np.ascontiguousarray(a, dtype="<f8").tobytes()
        n = len(b) >> 3
        self.u32(n)
        if n:
            self._pad(8)
            self.parts.append(b)
            self.o += len(b)

    def raw(self, chunk: bytes, offset_after: int) -> None:
        """Append pre-serialized bytes that bring the payload offset to ``offset_after``."""
        self.parts.append(chunk)
        self.o = offset_after

    def getvalue(self) -> bytes:
        return b"".join(self.parts)


class CdrReader:
    """Read fields in declaration order from serialized bytes."""

    __slots__ = ("b", "o")

    def __init__(self, data: bytes | memoryview) -> None:
        if len(data) < 4 or data[0] != 0 or data[1] != 1:
            raise CdrError(f"not little-endian plain CDR (encapsulation {bytes(data[:4]).hex()})")
        self.b = data
        self.o = 4  # buffer offset; alignment relative to the payload start (offset 4)

    def _align(self, n: int) -> None:
        self.o += -(self.o - 4) % n

    def u8(self) -> int:
        v = self.b[self.o]
        self.o += 1
        return v

    def u32(self) -> int:
        self._align(4)
        v = _U32.unpack_from(self.b, self.o)[0]
        self.o += 4
        return v

    def time_ns(self) -> int:
        self._align(4)
        sec, nsec = _TIME.unpack_from(self.b, self.o)
        self.o += 8
        return sec * 1_000_000_000 + nsec

    def f64(self) -> float:
        self._align(8)
        v = _F64.unpack_from(self.b, self.o)[0]
        self.o += 8
        return v

    def string(self) -> str:
        n = self.u32()
        if n == 0 or self.o + n > len(self.b):
            raise CdrError("bad string length")
        s = bytes(self.b[self.o:self.o + n - 1]).decode()
        self.o += n
        return s

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def f64seq(self) -> np.ndarray:
        n = self.u32()
        if not n:
            return np.zeros(0)
        self._align(8)
        if self.o + 8 * n > len(self.b):
            raise CdrError("sequence runs past the end of the message")
        a = np.frombuffer(self.b, dtype="<f8", count=n, offset=self.o)
        self.o += 8 * n
        return a



def stamp_of(data: bytes | memoryview) -> int:
    """The header stamp (ns) of a stamped message (its first field), or of a Clock."""
    if len(data) < 12 or data[1] != 1:
        raise CdrError("not little-endian plain CDR")
    sec, nsec = _TIME.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


# ----------------------------------------------------------------------------- messages
def encode_clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    sec, nsec = _sec_nsec(ns)
    return _HEADER + _TIME.pack(sec, nsec)


def decode_clock_ns(data: bytes | memoryview) -> int:
    try:
        return stamp_of(data)
    except struct.error as exc:
        raise CdrError(f"decode_clock_ns: malformed message ({exc})") from None


class _Layout:
    """A message's bytes as one ``struct`` format, for given strings and sequence lengths.

    The per-period messages repeat their strings (frame ids, joint names) and their sequence
    lengths, so each combination is laid out once (fields in declaration order, CDR alignment
    relative to the payload start as ``x`` pad bytes) and every message is then one
    ``Struct.pack`` of the encapsulation header, the stamp, the fixed parts (:attr:`fixed`,
    lengths and string bytes, in field order) and the numbers: a few microseconds instead of
    one Python call per field (``tests/test_cdr.py`` reads every layout back with rosidl).
    """

    __slots__ = ("fmt", "o", "fixed")

    def __init__(self) -> None:
        self.fmt = ["<4s"]  # the encapsulation header
        self.o = 0  # payload offset
        self.fixed: list[Any] = []

    def _pad(self, n: int) -> None:
        p = -self.o % n
        if p:
            self.fmt.append(f"{p}x")
            self.o += p

    def add(self, code: str, size: int, align: int) -> "_Layout":
        """A field of ``size`` bytes aligned to ``align``, packed with ``code`` (a value per message)."""
        self._pad(align)
        self.fmt.append(code)
        self.o += size
        return self

    def time(self) -> "_Layout":
        return self.add("iI", 8, 4)

    def f64(self, n: int = 1) -> "_Layout":
        return self.add(f"{n}d", 8 * n, 8) if n else self

    def u32(self, value: int) -> "_Layout":
        """A fixed uint32 (a length)."""
        self.fixed.append(value)
        return self.add("I", 4, 4)

    def string(self, text: str) -> "_Layout":
        b = text.encode() + b"\x00"
        self.u32(len(b))
        self.fixed.append(b)
        return self.add(f"{len(b)}s", len(b), 1)

    def strings(self, items: Sequence[str]) -> "_Layout":
        self.u32(len(items))
        for t in items:
            self.string(t)
        return self

    def f64seq(self, n: int) -> "_Layout":
        """A float64[] of a fixed length ``n`` (its count fixed, its ``n`` numbers per message)."""
        self.u32(n)
        return self.f64(n)

    def struct(self) -> struct.Struct:
        return struct.Struct("".join(self.fmt))


class _Layouts:
    """The :class:`_Layout` structs of one message type, by the key of their fixed parts (a few)."""

    def __init__(self, build, limit: int = 32) -> None:
        self.build = build  # key -> _Layout
        self.limit = limit
        self.cache: dict[Any, tuple[struct.Struct, tuple[Any, ...]]] = {}

    def get(self, key: Any) -> tuple[struct.Struct, tuple[Any, ...]]:
        hit = self.cache.get(key)
        if hit is None:
            if len(self.cache) >= self.limit:  # e.g. a frame_id changed many times at run time
                self.cache.clear()
            lay = self.build(*key)
            hit = self.cache[key] = (lay.struct(), tuple(lay.fixed))
        return hit


def _floats(a: np.ndarray | Sequence[float]) -> list[float]:
    """The numbers of a float64 sequence field as Python floats (what ``struct`` packs)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1:
        return a.tolist()
    return np.asarray(a, dtype=np.float64).ravel().tolist()


def _stamped(frame_id: str) -> _Layout:
    """The std_msgs/Header every stamped message starts with (its stamp packed per message)."""
    return _Layout().time().string(frame_id)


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


def _guarded(fn):
    """Turn the low-level errors of a truncated or foreign message into CdrError."""
    import functools

    @functools.wraps(fn)
    def wrapper(data):
        try:
            return fn(data)
        except (struct.error, IndexError, UnicodeDecodeError, ValueError) as exc:
            if isinstance(exc, CdrError):
                raise
            raise CdrError(f"{fn.__name__}: malformed message ({exc})") from None
    return wrapper


class _LayoutCache:
    """Offsets of the float64 sequences of messages whose other fields repeat (fixed names).

    The first message of a layout is parsed field by field; later ones whose bytes from the
    frame_id up to the first sequence of numbers are the same (a bytes comparison) are read
    at the cached offsets, which is what makes the hot path cheap.
    """

    def __init__(self, n_arrays: int, limit: int = 8) -> None:
        self.n = n_arrays
        self.limit = limit
        self.entries: dict[tuple[int, bytes], tuple[Any, tuple[tuple[int, int], ...]]] = {}
        self.static_end: dict[int, int] = {}  # message length -> end of the repeated part

    def lookup(self, data: bytes | memoryview):
        end = self.static_end.get(len(data))
        if end is None:
            return None
        return self.entries.get((len(data), bytes(data[12:end])))

    def store(self, data: bytes | memoryview, static_end: int, meta: Any, spans: tuple[tuple[int, int], ...]) -> None:
        if len(self.entries) >= self.limit:
            self.entries.clear()
            self.static_end.clear()
        self.static_end[len(data)] = static_end
        self.entries[(len(data), bytes(data[12:static_end]))] = (meta, spans)


_JS_LAYOUTS = _LayoutCache(3)
_SP_LAYOUTS = _LayoutCache(6)


def _arrays(data: bytes | memoryview, spans: tuple[tuple[int, int, int], ...]) -> list[np.ndarray] | None:
    """The sequences at cached (count offset, data offset, length), or None if a count differs."""
    out = []
    for co, o, n in spans:
        if _U32.unpack_from(data, co)[0] != n:
            return None
        out.append(np.frombuffer(data, dtype="<f8", count=n, offset=o) if n else np.zeros(0))
    return out


def _read_arrays(r: CdrReader, count: int) -> tuple[list[np.ndarray], tuple[tuple[int, int, int], ...]]:
    """Read ``count`` float64 sequences, and their (count offset, data offset, length)."""
    out, spans = [], []
    for _ in range(count):
        r._align(4)
        co = r.o
        a = r.f64seq()
        out.append(a)
        spans.append((co, r.o - 8 * a.size, a.size))
    return out, tuple(spans)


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
