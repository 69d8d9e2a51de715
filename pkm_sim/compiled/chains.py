"""Compiled (numba) kinematics of the chains, one chain at a time, for the compiled loops.

Twins of the readable formulas, in plain floats, reading the robot's geometry from a workspace of
:func:`pkm_sim.compiled.layout.pack_params` (``P_H``, ``P_L2``, ``P_L3``, ``P_CG``, ``P_SG``, ``P_AX``,
``P_AY``, ``P_LOCK``):

* :func:`chain_rho`: eq. 2, the vector A_i C_i (:func:`pkm_sim.kinematics.rho`);
* :func:`chain_ik`: eq. 3-5 with atan2 (:func:`~pkm_sim.kinematics.ik_coefficients`,
  :func:`~pkm_sim.kinematics.theta_eq4`, :func:`~pkm_sim.kinematics.beta_eq5`);
* :func:`chain_rates`: the chain's rates and accelerations from G qd = 0 and G qdd = -Gdot qd
  (:func:`pkm_planner.setpoints.complete_states`, per chain);
* :func:`path_point`: a straight-line quintic move (:meth:`pkm_planner.trajectory.PosePath.evaluate`),
  from the rows of :func:`pack_path`.

The type-I indicator of a chain and det(A) / (l3^3 h) of the normalised rows are
:func:`pkm_sim.compiled.terms.type1_of_chain` and :func:`pkm_sim.compiled.terms.normalized_det` (the stepper's).
``tests/model/test_formulas.py`` pins each to its readable twin.  Angles in rad, lengths in m.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .jit import JIT_INLINE, njit
from .layout import P_AX, P_AY, P_CG, P_H, P_L2, P_L3, P_SG
from .numerics import wrap_angle

__all__ = ["chain_rho", "chain_ik", "chain_rates", "path_point", "pack_path",
           "PATH_T0", "PATH_T", "PATH_XA", "PATH_DX", "PATH_XB", "PATH_V0", "PATH_A0", "PATH_MOVING", "PATH_ROW"]

#: Columns of a row of :func:`pack_path` (one row per move; row 0 also holds the first pose in PATH_XA
#: when the path has no move): start time (s), duration (s), start pose, pose change, end pose (m, m, rad),
#: the rate and acceleration the move starts with (m/s, rad/s and their rates; row 0 of a path that starts
#: moving), and 1.0 where those are not zero.
PATH_T0, PATH_T, PATH_XA, PATH_DX, PATH_XB, PATH_V0, PATH_A0, PATH_MOVING, PATH_ROW = 0, 1, 2, 5, 8, 11, 14, 17, 18


@njit(**JIT_INLINE)
def chain_rho(w, i, x, y, ca, sa, z):
    """Eq. 2 for chain i (0-based): (rho_x, rho_y) = [x, y] + h e(alpha + gamma_i + pi/2) - zeta_i e(gamma_i)
    - a e(gamma_i + pi/2) (m), with ``ca``, ``sa`` = cos, sin alpha and z = zeta_i (m)."""
    cg = w[P_CG + i]
    sg = w[P_SG + i]
    h = w[P_H]
    # e(alpha + gamma + pi/2) = (-sin(alpha + gamma), cos(alpha + gamma))
    return (x - h * (sa * cg + ca * sg) - w[P_AX + i] - z * cg,
            y + h * (ca * cg - sa * sg) - w[P_AY + i] - z * sg)


@njit(**JIT_INLINE)
def chain_ik(w, rx, ry, s):
    """Eq. 3-5 for one chain at rho = (rx, ry) (m), branch sign s: (D (m^4), theta, beta (rad, wrapped));
    theta and beta are NaN where D < 0 (the chain does not close)."""
    l2 = w[P_L2]
    l3 = w[P_L3]
    e1 = -2.0 * l2 * ry
    e2 = -2.0 * l2 * rx
    e3 = rx * rx + ry * ry + l2 * l2 - l3 * l3
    disc = e1 * e1 + e2 * e2 - e3 * e3
    if disc < 0.0:
        return disc, math.nan, math.nan
    th = wrap_angle(2.0 * math.atan2(-e1 + s * math.sqrt(disc), e3 - e2))
    be = wrap_angle(math.atan2(ry - l2 * math.sin(th), rx - l2 * math.cos(th)))
    return disc, th, be


@njit(**JIT_INLINE)
def chain_rates(w, i, th, be, ca, sa, xd, yd, ad, xdd, ydd, add, zd, zdd):
    """Chain i's (thetad, betad, thetadd, betadd) (rad/s, rad/s^2) for the pose rates (xd, yd, ad) and
    accelerations (xdd, ydd, add), the slider's zd, zdd (m/s, m/s^2), at theta, beta (rad); ``ca``,
    ``sa`` = cos, sin alpha.  Returns (ok, ...): ok False at a type-I singularity of the chain
    (|sin(beta - theta)| <= 1e-12), where the rates are undefined (zeros)."""
    l2 = w[P_L2]
    l3 = w[P_L3]
    h = w[P_H]
    st = math.sin(th)
    ct = math.cos(th)
    sb = math.sin(be)
    cb = math.cos(be)
    if abs(l2 * l3 * math.sin(be - th)) <= 1e-12 * l2 * l3:
        return False, 0.0, 0.0, 0.0, 0.0
    cg = w[P_CG + i]
    sg = w[P_SG + i]
    sp = ca * cg - sa * sg  # sin(alpha + gamma + pi/2)
    cp = -(sa * cg + ca * sg)  # cos(alpha + gamma + pi/2)
    a11 = -l2 * st
    a12 = -l3 * sb
    a21 = l2 * ct
    a22 = l3 * cb
    det = a11 * a22 - a12 * a21
    r1 = -(cg * zd - xd + h * sp * ad)
    r2 = -(sg * zd - yd - h * cp * ad)
    thd = (r1 * a22 - a12 * r2) / det
    bd = (a11 * r2 - a21 * r1) / det
    ad2 = ad * ad
    bias_x = -l2 * ct * thd * thd - l3 * cb * bd * bd + h * cp * ad2
    bias_y = -l2 * st * thd * thd - l3 * sb * bd * bd + h * sp * ad2
    r1 = -(cg * zdd - xdd + h * sp * add) - bias_x
    r2 = -(sg * zdd - ydd - h * cp * add) - bias_y
    return True, thd, bd, (r1 * a22 - a12 * r2) / det, (a11 * r2 - a21 * r1) / det


@njit(**JIT_INLINE)
def path_point(path, t, out):
    """The pose, its rate and acceleration at t (s) of the path packed by :func:`pack_path`, into
    out[0:3], out[3:6], out[6:9] (m, m, rad and rates): before the first move its first pose, at
    rest; after a move's end its end pose, at rest; in a move the start pose plus the quintic
    s(tau) times the pose change, plus, for a move that starts moving, the Hermite terms of its start
    rate and acceleration (:func:`pkm_planner.trajectory.start_basis`)."""
    n = path.shape[0]
    k = -1
    for j in range(n):
        if path[j, PATH_T] > 0.0 and path[j, PATH_T0] <= t:
            k = j
    for c in range(9):
        out[c] = 0.0
    if k < 0:
        for c in range(3):
            out[c] = path[0, PATH_XA + c]
        return
    T = path[k, PATH_T]
    tau = (t - path[k, PATH_T0]) / T
    if tau >= 1.0:
        for c in range(3):
            out[c] = path[k, PATH_XB + c]
        return
    if tau < 0.0:
        tau = 0.0
    s = tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    u = 1.0 - tau
    ds = 30.0 * tau * tau * (u * u)
    dds = 60.0 * tau * u * (1.0 - 2.0 * tau)
    for c in range(3):
        dx = path[k, PATH_DX + c]
        out[c] = path[k, PATH_XA + c] + s * dx
        out[3 + c] = (ds / T) * dx
        out[6 + c] = (dds / (T * T)) * dx
    if path[k, PATH_MOVING] != 0.0:
        t2 = tau * tau
        b1 = tau * (1.0 + t2 * (-6.0 + tau * (8.0 - 3.0 * tau)))
        db1 = 1.0 + t2 * (-18.0 + tau * (32.0 - 15.0 * tau))
        ddb1 = tau * (-36.0 + tau * (96.0 - 60.0 * tau))
        b2 = 0.5 * t2 * (1.0 + tau * (-3.0 + tau * (3.0 - tau)))
        db2 = tau * (1.0 + tau * (-4.5 + tau * (6.0 - 2.5 * tau)))
        ddb2 = 1.0 + tau * (-9.0 + tau * (18.0 - 10.0 * tau))
        for c in range(3):
            v = path[k, PATH_V0 + c]
            a = path[k, PATH_A0 + c]
            out[c] += T * v * b1 + T * T * a * b2
            out[3 + c] += v * db1 + T * a * db2
            out[6 + c] += v * ddb1 / T + a * ddb2


def pack_path(poses: Any, starts: Any, durations: Any, start_velocity: Any = None,
              start_acceleration: Any = None) -> np.ndarray:
    """The rows of :func:`path_point` for moves k from ``poses[k]`` to ``poses[k + 1]`` (m, m, rad)
    starting at ``starts[k]`` (s) and lasting ``durations[k]`` (s), the first move starting with the
    rate ``start_velocity`` and acceleration ``start_acceleration`` (None: at rest); one row of
    duration 0 holding the first pose for a path without a move."""
    P = np.asarray(poses, dtype=float).reshape(-1, 3)
    n = max(P.shape[0] - 1, 0)
    out = np.zeros((max(n, 1), PATH_ROW))
    out[0, PATH_XA:PATH_XA + 3] = P[0]
    out[0, PATH_XB:PATH_XB + 3] = P[0]
    for k in range(n):
        out[k, PATH_T0] = float(starts[k])
        out[k, PATH_T] = float(durations[k])
        out[k, PATH_XA:PATH_XA + 3] = P[k]
        out[k, PATH_DX:PATH_DX + 3] = P[k + 1] - P[k]
        out[k, PATH_XB:PATH_XB + 3] = P[k + 1]
    if n > 0:
        for col, r in ((PATH_V0, start_velocity), (PATH_A0, start_acceleration)):
            if r is not None:
                out[0, col:col + 3] = np.asarray(r, dtype=float).reshape(3)
        out[0, PATH_MOVING] = float(np.any(out[0, PATH_V0:PATH_A0 + 3] != 0.0))
    return out
