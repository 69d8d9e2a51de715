"""Two elementary formulas of the model, each with one home: :func:`wrap_angle` and :func:`det3`.

Their compiled twins (:mod:`pkm_sim.compiled.numerics`) are pinned to them by tests/model/test_formulas.py.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["wrap_angle", "det3"]

_TWO_PI = 2.0 * math.pi


def wrap_angle(angle):
    """Angle(s) in rad wrapped to (-pi, pi]; values already inside are returned unchanged (bit for bit).

    A Python float gives a float, anything else an array (a numpy scalar for a 0-d input)."""
    if type(angle) is float:
        if -math.pi < angle <= math.pi:
            return angle
        return math.pi - (math.pi - angle) % _TWO_PI
    a = np.asarray(angle, dtype=float)
    out = np.where((a > -math.pi) & (a <= math.pi), a, math.pi - np.mod(math.pi - a, _TWO_PI))
    return out if out.ndim else out[()]


def det3(r0, r1, r2):
    """The determinant of the 3x3 matrix of rows r0, r1, r2 (each three numbers or arrays of the same
    shape), expanded along the first row."""
    return (r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
            + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]))
