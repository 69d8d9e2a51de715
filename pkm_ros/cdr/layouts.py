"""Message layouts: the bytes of a message whose strings and sequence lengths repeat, packed or read
in one pass."""
from __future__ import annotations

import struct
from typing import Any, Sequence

import numpy as np

from .plain import _U32, CdrError, CdrReader

__all__: list[str] = []  # the package's own helpers (pkm_ros.cdr.messages)


class _Layout:
    """A message's bytes as one ``struct`` format, for given strings and sequence lengths.

    The per-period messages repeat their strings (frame ids, joint names) and their sequence
    lengths, so each combination is laid out once (fields in declaration order, CDR alignment
    relative to the payload start as ``x`` pad bytes) and every message is then one
    ``Struct.pack`` of the encapsulation header, the stamp, the fixed parts (:attr:`fixed`,
    lengths and string bytes, in field order) and the numbers: a few microseconds instead of
    one Python call per field (``tests/ros/test_cdr.py`` reads every layout back with rosidl).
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


