"""The CDR reader and writer, the stamp of a message and ``rosgraph_msgs/Clock``."""
from __future__ import annotations

import struct
from typing import Sequence

import numpy as np

__all__ = ["CdrWriter", "CdrReader", "CdrError", "stamp_of", "encode_clock", "decode_clock_ns"]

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


def encode_clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    sec, nsec = _sec_nsec(ns)
    return _HEADER + _TIME.pack(sec, nsec)


def decode_clock_ns(data: bytes | memoryview) -> int:
    try:
        return stamp_of(data)
    except struct.error as exc:
        raise CdrError(f"decode_clock_ns: malformed message ({exc})") from None

