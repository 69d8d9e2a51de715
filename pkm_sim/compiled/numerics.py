"""Scalar formulas the kernels inline: the compiled twins of :mod:`pkm_sim.numerics`
(:func:`wrap_angle`, :func:`det3`, pinned against them by tests/model/test_formulas.py), the one 3x3
inverse of the kernels (:func:`inverse3`) and a 3x3 solve by Cramer's rule (:func:`solve3`)."""
from __future__ import annotations

import math

from .jit import JIT_INLINE, njit

__all__ = ["wrap_angle", "det3", "inverse3", "solve3"]


@njit(**JIT_INLINE)
def det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """The determinant of the 3x3 matrix of rows (a00, a01, a02), (a10, ...), (a20, ...), by the first row."""
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@njit(**JIT_INLINE)
def wrap_angle(a):
    """Compiled twin of :func:`pkm_sim.numerics.wrap_angle` for one angle: a (rad) wrapped to (-pi, pi],
    unchanged where it is inside."""
    if -math.pi < a <= math.pi:
        return a
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


@njit(**JIT_INLINE)
def inverse3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """(det A, A^-1 by rows) of the 3x3 matrix A of rows (a00, a01, a02), (a10, ...), (a20, ...), by
    cofactors; the entries are not finite where det A = 0 (the caller tests det A)."""
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    inv = 1.0 / det
    return (det, c00 * inv, (a02 * a21 - a01 * a22) * inv, (a01 * a12 - a02 * a11) * inv,
            c01 * inv, (a00 * a22 - a02 * a20) * inv, (a02 * a10 - a00 * a12) * inv,
            c02 * inv, (a01 * a20 - a00 * a21) * inv, (a00 * a11 - a01 * a10) * inv)


@njit(**JIT_INLINE)
def solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2):
    """x of the 3x3 system A x = b (A by rows) by Cramer's rule, and det A; x is NaN where det A = 0."""
    det = det3(a00, a01, a02, a10, a11, a12, a20, a21, a22)
    if det == 0.0:
        return math.nan, math.nan, math.nan, det
    x0 = det3(b0, a01, a02, b1, a11, a12, b2, a21, a22) / det
    x1 = det3(a00, b0, a02, a10, b1, a12, a20, b2, a22) / det
    x2 = det3(a00, a01, b0, a10, a11, b1, a20, a21, b2) / det
    return x0, x1, x2, det
