"""Compiled (numba) kinematics of a slider profile along a path: the constraint values and gradients of
the optimised profile (:mod:`pkm_planner.optimized`), so that its optimisation is not a run's cost.

* :func:`profile_kinematics`: at N (pose, zeta) samples the type-II margin |det A| / (l3^3 h) (-1 where
  a chain does not close), its zeta-gradient, the leg reach measure sin^2(beta_i - theta_i) (smooth
  through the reach limit) and its gradient: the twin of ``pkm_planner.optimized._Samples.evaluate``;
* :func:`profile_deflected`: the margin left where a wrench pushes the platform (the statically
  deflected states of :func:`pkm_sim.kinematics.deflected_margin`, the wrench either way) and its
  zeta-gradient by central differences.

The robot's geometry is read from a workspace of :func:`pkm_sim.compiled.layout.pack_params`; ``branches``
(3,) are the IK signs.  Units: m, rad; the margins are unit-free, their gradients 1/m.
"""
from __future__ import annotations

import math

import numpy as np

from .chains import chain_ik, chain_rho
from .jit import JIT, JIT_INLINE, njit
from .layout import P_CG, P_H, P_L2, P_L3, P_LOCK, P_SG
from .numerics import det3, solve3

__all__ = ["profile_kinematics", "profile_deflected"]


@njit(**JIT_INLINE)
def _pose_chains(w, x, y, al, z0, z1, z2, branches, th, be):
    """IK of the three chains at (x, y, alpha) and sliders (z0, z1, z2) into th, be (3,); False if one
    does not close."""
    ca = math.cos(al)
    sa = math.sin(al)
    zs = (z0, z1, z2)
    for i in range(3):
        rx, ry = chain_rho(w, i, x, y, ca, sa, zs[i])
        disc, t, b = chain_ik(w, rx, ry, branches[i])
        if disc < 0.0:
            return False
        th[i] = t
        be[i] = b
    return True


@njit(**JIT_INLINE)
def _det_n(w, al, be):
    """det(A) / (l3^3 h) at orientation al and beta (3,), from the rows [cos b, sin b, sin(b - g - al - pi/2)]."""
    ca = math.cos(al)
    sa = math.sin(al)
    r = np.empty(9)
    for i in range(3):
        cb = math.cos(be[i])
        sb = math.sin(be[i])
        r[3 * i] = cb
        r[3 * i + 1] = sb
        r[3 * i + 2] = -(cb * (ca * w[P_CG + i] - sa * w[P_SG + i]) + sb * (sa * w[P_CG + i] + ca * w[P_SG + i]))
    return det3(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])


@njit(**JIT)
def profile_kinematics(w, X, Z, branches, want_grad, margin, dmargin, sin2, dsin2, reach):
    """At each sample n: margin[n] = |det A| / (l3^3 h) (-1 where a chain does not close, reach[n]
    False), dmargin[n] (3,) its gradient in zeta with the pose held (0 where unreachable), sin2[n] (3,)
    = 1 - cos^2(beta_i - theta_i) by the law of cosines and dsin2[n] its zeta_i-derivative."""
    l2 = w[P_L2]
    l3 = w[P_L3]
    th = np.empty(3)
    be = np.empty(3)
    rows = np.empty((3, 3))
    drows = np.empty((3, 3))
    dbeta = np.empty(3)
    for n in range(X.shape[0]):
        x, y, al = X[n, 0], X[n, 1], X[n, 2]
        ca = math.cos(al)
        sa = math.sin(al)
        ok = True
        for i in range(3):
            cg = w[P_CG + i]
            sg = w[P_SG + i]
            rx, ry = chain_rho(w, i, x, y, ca, sa, Z[n, i])
            c = (rx * rx + ry * ry - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
            sin2[n, i] = 1.0 - c * c
            dsin2[n, i] = 2.0 * c * (rx * cg + ry * sg) / (l2 * l3)
            disc, t, b = chain_ik(w, rx, ry, branches[i])
            if disc < 0.0:
                ok = False
                continue
            th[i] = t
            be[i] = b
        reach[n] = ok
        for i in range(3):
            dmargin[n, i] = 0.0
        if not ok:
            margin[n] = -1.0
            continue
        for i in range(3):
            cb = math.cos(be[i])
            sb = math.sin(be[i])
            cag = ca * w[P_CG + i] - sa * w[P_SG + i]
            sag = sa * w[P_CG + i] + ca * w[P_SG + i]
            rows[i, 0] = cb
            rows[i, 1] = sb
            rows[i, 2] = -(cb * cag + sb * sag)
            drows[i, 0] = -sb
            drows[i, 1] = cb
            drows[i, 2] = sb * cag - cb * sag
            sbt = math.sin(be[i] - th[i])
            dbeta[i] = ((w[P_CG + i] * math.cos(th[i]) + w[P_SG + i] * math.sin(th[i])) / (l3 * sbt)
                        if abs(sbt) > 1e-9 else 0.0)
        det = det3(rows[0, 0], rows[0, 1], rows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2], rows[2, 0], rows[2, 1],
                   rows[2, 2])
        margin[n] = abs(det)
        if want_grad:
            sgn = 1.0 if det > 0.0 else (-1.0 if det < 0.0 else 0.0)
            dmargin[n, 0] = sgn * det3(drows[0, 0], drows[0, 1], drows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2],
                                       rows[2, 0], rows[2, 1], rows[2, 2]) * dbeta[0]
            dmargin[n, 1] = sgn * det3(rows[0, 0], rows[0, 1], rows[0, 2], drows[1, 0], drows[1, 1], drows[1, 2],
                                       rows[2, 0], rows[2, 1], rows[2, 2]) * dbeta[1]
            dmargin[n, 2] = sgn * det3(rows[0, 0], rows[0, 1], rows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2],
                                       drows[2, 0], drows[2, 1], drows[2, 2]) * dbeta[2]


@njit(**JIT)
def _deflected(w, x, y, al, z0, z1, z2, branches, kinv, wrench, out, th, be):
    """out[0], out[1]: sign(det A) det(A) / (l3^3 h) of the two statically deflected states (the wrench
    +w and -w) at pose (x, y, al) and sliders (z0, z1, z2); -1 where a state is out of reach."""
    out[0] = -1.0
    out[1] = -1.0
    if not _pose_chains(w, x, y, al, z0, z1, z2, branches, th, be):
        return
    l2 = w[P_L2]
    l3 = w[P_L3]
    h = w[P_H]
    ca = math.cos(al)
    sa = math.sin(al)
    a = np.empty(9)  # A (eq. 7) by rows
    bt = np.empty(3)  # b_ii = l2 l3 sin(beta_i - theta_i)
    bz = np.empty(3)  # b_i,i+3 = l3 cos(beta_i - gamma_i)
    for i in range(3):
        cb = math.cos(be[i])
        sb = math.sin(be[i])
        cag = ca * w[P_CG + i] - sa * w[P_SG + i]
        sag = sa * w[P_CG + i] + ca * w[P_SG + i]
        a[3 * i] = l3 * cb
        a[3 * i + 1] = l3 * sb
        a[3 * i + 2] = -l3 * h * (cb * cag + sb * sag)
        bt[i] = l2 * l3 * math.sin(be[i] - th[i])
        bz[i] = l3 * (cb * w[P_CG + i] + sb * w[P_SG + i])
    sign = 1.0 if det3(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]) >= 0.0 else -1.0
    # v = A^-T w; dTheta = K^-1 B^T v; u = B dTheta; dX = A^-1 u
    v0, v1, v2, d = solve3(a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8], wrench[0], wrench[1], wrench[2])
    if d == 0.0 or not math.isfinite(v0 + v1 + v2):
        return
    vs = (v0, v1, v2)
    dth = np.empty(3)
    dz = np.empty(3)
    u = np.empty(3)
    for i in range(3):
        dth[i] = kinv[i] * bt[i] * vs[i]
        dz[i] = kinv[3 + i] * bz[i] * vs[i] if w[P_LOCK + i] == 0.0 else 0.0
        u[i] = bt[i] * dth[i] + bz[i] * dz[i]
    dx, dy, da, d = solve3(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], u[0], u[1], u[2])
    for k in range(2):
        s = 1.0 if k == 0 else -1.0
        if _pose_chains(w, x + s * dx, y + s * dy, al + s * da, z0 + s * dz[0], z1 + s * dz[1], z2 + s * dz[2],
                        branches, th, be):
            out[k] = sign * _det_n(w, al + s * da, be)
        else:
            out[k] = -1.0


@njit(**JIT)
def profile_deflected(w, X, Z, branches, kinv, wrench, active, fd_step, want_grad, m, dm):
    """At each sample n: m[n, k] the margin left in the statically deflected state k (the wrench ``wrench``
    (3,), N, N, N m, then its opposite) with the actuators as springs of compliance ``kinv`` (6,) (rad / N m,
    m / N; :func:`pkm_sim.kinematics.deflected_margin`), and dm[n, k] (3,) its zeta-gradient by central
    differences of step ``fd_step`` (m) in the ``active`` chains (0 elsewhere)."""
    th = np.empty(3)
    be = np.empty(3)
    o = np.empty(2)
    op = np.empty(2)
    om = np.empty(2)
    zz = np.empty(3)
    for n in range(X.shape[0]):
        _deflected(w, X[n, 0], X[n, 1], X[n, 2], Z[n, 0], Z[n, 1], Z[n, 2], branches, kinv, wrench, o, th, be)
        m[n, 0] = o[0]
        m[n, 1] = o[1]
        for k in range(2):
            for i in range(3):
                dm[n, k, i] = 0.0
        if not want_grad:
            continue
        for i in range(3):
            if not active[i]:
                continue
            for c in range(3):
                zz[c] = Z[n, c]
            zz[i] = Z[n, i] + fd_step
            _deflected(w, X[n, 0], X[n, 1], X[n, 2], zz[0], zz[1], zz[2], branches, kinv, wrench, op, th, be)
            zz[i] = Z[n, i] - fd_step
            _deflected(w, X[n, 0], X[n, 1], X[n, 2], zz[0], zz[1], zz[2], branches, kinv, wrench, om, th, be)
            for k in range(2):
                if op[k] > -1.0 and om[k] > -1.0:
                    dm[n, k, i] = (op[k] - om[k]) / (2.0 * fd_step)
