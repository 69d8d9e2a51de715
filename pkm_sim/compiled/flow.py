"""The compiled (numba) gradient flow of paper eq. 22: the integration step behind
:class:`pkm_planner.redundancy.GradientFlow` and the study loop (:mod:`pkm_sim.compiled.study_loop`).

Twins of the readable flow in :mod:`pkm_planner.redundancy` (which stays the reference; the tests
compare them to rounding):

* :func:`phi_gradient`: the analytic gradient of phi at a fixed pose (``_ScalarPhi.grad``, equal to
  :func:`pkm_planner.redundancy.phi_terms`'s gradient);
* :func:`flow_drive`: ``GradientFlow._drive``, the velocity-independent acceleration and the damping;
* :func:`flow_advance`: ``GradientFlow._advance``, one velocity-Verlet step with the acceleration
  bound, the braking governor and the hard stop;
* :func:`flow_start`: ``GradientFlow.reset``, the optional settling at the frozen start pose;
* :func:`flow_extend`: grid nodes j0 + 1 .. j1 of the flow; :func:`flow_sample_many`:
  ``GradientFlow.sample`` at many times (grid values, or the quintic Hermite interpolant between them).

The flow's parameters are one float64 vector (:func:`pack_flow`, offsets ``F_*``); the robot's
geometry is read from a workspace of :func:`pkm_sim.compiled.layout.pack_params`; the path from the rows
of :func:`pkm_sim.compiled.chains.pack_path`.  Units: zeta m, rates m/s, m/s^2; phi is unit-free and its
gradient 1/m.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from .chains import chain_ik, chain_rho, path_point
from .jit import JIT, JIT_INLINE, njit
from .layout import P_CG, P_L2, P_L3, P_SG
from .numerics import det3

__all__ = ["pack_flow", "phi_gradient", "flow_drive", "flow_advance", "flow_start", "flow_extend",
           "flow_sample_many", "hermite_quintic", "F_STEP", "F_SIZE", "MEASURE_CODE"]

# -- offsets of the parameter vector of pack_flow
F_GAIN, F_DAMP, F_SSTIFF, F_SDAMP, F_AMAX, F_STEP = 0, 1, 2, 3, 4, 5
F_MEASURE, F_TARGET, F_W2, F_W1, F_U0, F_PREVIEW = 6, 7, 8, 9, 10, 11
F_SOFT_LO, F_SOFT_HI, F_STOP_LO, F_STOP_HI, F_LIM_LO, F_LIM_HI = 12, 15, 18, 21, 24, 27  # (3,) each, m
F_ACTIVE, F_BRANCH = 30, 33  # (3,) each: 1.0 for an active slider; the IK branch signs
F_SIZE = 36
# -- the scratch vector of the flow kernels (no allocation per step): path point (9), the second pose's
#    gradient (3), g and the damping of a step (3 + 3), the governor's deceleration (3), the stroke hits
#    (3), phi_gradient's work (33)
S_POINT, S_G2, S_G, S_CD, S_NEED, S_HIT, S_PHI, S_SIZE = 0, 9, 12, 15, 18, 21, 24, 57
#: ``measure`` of phi as :func:`pack_flow` codes it (the compiled gradient has no ``sigma``).
MEASURE_CODE = {"det": 0.0, "log_det": 1.0}


def pack_flow(*, gain: float, damping: float, stroke_stiffness: float, stroke_damping: float,
              max_acceleration: float, step: float, measure: str, margin_target: float, weight_type2: float,
              weight_leg_reach: float, leg_reach_threshold: float, preview_time: float, soft: Any, stop: Any,
              limits: Any, active: Sequence[bool], branches: Sequence[int]) -> np.ndarray:
    """The parameter vector of the flow (SI units; see :class:`pkm_planner.redundancy.GradientFlow`):
    ``soft``, ``stop``, ``limits`` are (3, 2) [lower, upper] slider positions (m) of the end-of-stroke
    zone, of the governor's stop points and of the stroke."""
    f = np.zeros(F_SIZE)
    f[F_GAIN], f[F_DAMP], f[F_SSTIFF], f[F_SDAMP] = gain, damping, stroke_stiffness, stroke_damping
    f[F_AMAX], f[F_STEP], f[F_MEASURE], f[F_TARGET] = max_acceleration, step, MEASURE_CODE[measure], margin_target
    f[F_W2], f[F_W1], f[F_U0], f[F_PREVIEW] = weight_type2, weight_leg_reach, leg_reach_threshold ** 2, preview_time
    for off, arr in ((F_SOFT_LO, soft), (F_STOP_LO, stop), (F_LIM_LO, limits)):
        a = np.asarray(arr, dtype=float).reshape(3, 2)
        f[off:off + 3] = a[:, 0]
        f[off + 3:off + 6] = a[:, 1]
    f[F_ACTIVE:F_ACTIVE + 3] = np.asarray(active, dtype=bool)
    f[F_BRANCH:F_BRANCH + 3] = np.asarray(branches, dtype=float)
    return f


@njit(**JIT)
def phi_gradient(w, f, x, y, al, z, out, work):
    """grad phi (1/m) at the fixed pose (x, y, alpha) and sliders z (3,) into out (3,): the analytic
    gradient of the margin term (measure det, log_det, or the one-sided barrier of margin_target) and
    of the leg reach penalty, zero for locked chains (see :func:`pkm_planner.redundancy.phi_terms`).
    ``work`` (33,) scratch."""
    l2 = w[P_L2]
    l3 = w[P_L3]
    u0 = f[F_U0]
    ca = math.cos(al)
    sa = math.sin(al)
    ok = True
    rows = work[0:9].reshape((3, 3))
    drows = work[9:18].reshape((3, 3))
    dbeta = work[18:21]
    sin2 = work[21:24]
    dsin2 = work[24:27]
    wt = work[27:30]
    dw = work[30:33]
    for i in range(3):
        dbeta[i] = 0.0
        cg = w[P_CG + i]
        sg = w[P_SG + i]
        rx, ry = chain_rho(w, i, x, y, ca, sa, z[i])
        c = (rx * rx + ry * ry - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
        sin2[i] = 1.0 - c * c
        dsin2[i] = 2.0 * c * (rx * cg + ry * sg) / (l2 * l3)
        disc, th, be = chain_ik(w, rx, ry, f[F_BRANCH + i])
        if disc < 0.0:
            ok = False
            continue
        cb = math.cos(be)
        sb = math.sin(be)
        cag = ca * cg - sa * sg
        sag = sa * cg + ca * sg
        rows[i, 0] = cb
        rows[i, 1] = sb
        rows[i, 2] = -(cb * cag + sb * sag)  # sin(beta - gamma - alpha - pi/2)
        drows[i, 0] = -sb
        drows[i, 1] = cb
        drows[i, 2] = sb * cag - cb * sag  # cos(beta - gamma - alpha - pi/2)
        sbt = math.sin(be - th)
        dbeta[i] = (cg * math.cos(th) + sg * math.sin(th)) / (l3 * sbt) if sbt != 0.0 else 0.0
    for i in range(3):
        out[i] = 0.0
    if ok:
        det = det3(rows[0, 0], rows[0, 1], rows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2],
                   rows[2, 0], rows[2, 1], rows[2, 2])
        sgn = 1.0 if det > 0.0 else (-1.0 if det < 0.0 else 0.0)
        m = abs(det)
        dm0 = sgn * det3(drows[0, 0], drows[0, 1], drows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2],
                         rows[2, 0], rows[2, 1], rows[2, 2]) * dbeta[0]
        dm1 = sgn * det3(rows[0, 0], rows[0, 1], rows[0, 2], drows[1, 0], drows[1, 1], drows[1, 2],
                         rows[2, 0], rows[2, 1], rows[2, 2]) * dbeta[1]
        dm2 = sgn * det3(rows[0, 0], rows[0, 1], rows[0, 2], rows[1, 0], rows[1, 1], rows[1, 2],
                         drows[2, 0], drows[2, 1], drows[2, 2]) * dbeta[2]
        for i in range(3):
            wt[i] = 1.0
            dw[i] = 0.0
            if f[F_ACTIVE + i] != 0.0:
                r = sin2[i] / u0
                if r < 1.0:
                    wt[i] = r * (2.0 - r)
                    dw[i] = (2.0 - 2.0 * r) / u0
        W = wt[0] * wt[1] * wt[2]
        M = m * W
        if f[F_MEASURE] == 1.0:
            fac = 1.0 / M if M > 0.0 else 0.0
        elif f[F_TARGET] > 0.0:
            short = max(f[F_TARGET] - M, 0.0) / f[F_TARGET]
            fac = 2.0 * short / f[F_TARGET]
        else:
            fac = 1.0
        out[0] = f[F_W2] * fac * (dm0 * W + m * (wt[1] * wt[2]) * dw[0] * dsin2[0])
        out[1] = f[F_W2] * fac * (dm1 * W + m * (wt[0] * wt[2]) * dw[1] * dsin2[1])
        out[2] = f[F_W2] * fac * (dm2 * W + m * (wt[0] * wt[1]) * dw[2] * dsin2[2])
    for i in range(3):
        if f[F_ACTIVE + i] == 0.0:
            out[i] = 0.0
            continue
        lack = max(u0 - sin2[i], 0.0) / u0
        out[i] += f[F_W1] * 2.0 * lack / u0 * dsin2[i]


@njit(**JIT)
def flow_drive(w, f, path, t, frozen, pose0, z, g, cdamp, scratch):
    """``GradientFlow._drive``: g (3,) the velocity-independent acceleration (m/s^2) and cdamp (3,) the
    damping coefficient (1/s) at sliders z, phi looking at X(t) and X(t + preview) (or, ``frozen``,
    at pose0 (3,) only).  ``scratch`` (S_SIZE,) work space (its S_POINT, S_G2 and S_PHI parts)."""
    pt = scratch[S_POINT:S_POINT + 9]
    work = scratch[S_PHI:S_SIZE]
    if frozen:
        phi_gradient(w, f, pose0[0], pose0[1], pose0[2], z, g, work)
    else:
        path_point(path, t, pt)
        phi_gradient(w, f, pt[0], pt[1], pt[2], z, g, work)
        if f[F_PREVIEW] > 0.0:
            g2 = scratch[S_G2:S_G2 + 3]
            path_point(path, t + f[F_PREVIEW], pt)
            phi_gradient(w, f, pt[0], pt[1], pt[2], z, g2, work)
            for i in range(3):
                g[i] = (g[i] + g2[i]) / 2.0
    for i in range(3):
        pen = max(z[i] - f[F_SOFT_HI + i], 0.0) - max(f[F_SOFT_LO + i] - z[i], 0.0)
        g[i] = f[F_GAIN] * g[i] - f[F_SSTIFF] * pen
        cdamp[i] = f[F_DAMP] + (f[F_SDAMP] if pen != 0.0 else 0.0)
        if f[F_ACTIVE + i] == 0.0:
            g[i] = 0.0


@njit(**JIT)
def flow_advance(w, f, path, t_next, frozen, pose0, z, v, a, zn, vn, an, counters, scratch):
    """``GradientFlow._advance``: the state (zn, vn, an) one step ``F_STEP`` after (z, v, a); counters[0]
    counts the steps that hit the stroke's end, counters[1] the braking governor's."""
    h = f[F_STEP]
    hit = scratch[S_HIT:S_HIT + 3]
    any_hit = False
    for i in range(3):
        zi = z[i] + h * v[i] + 0.5 * h * h * a[i]
        out = zi < f[F_LIM_LO + i] or zi > f[F_LIM_HI + i]
        hit[i] = 1.0 if out else 0.0
        if out and f[F_ACTIVE + i] != 0.0:
            any_hit = True
        zn[i] = min(max(zi, f[F_LIM_LO + i]), f[F_LIM_HI + i])
    if any_hit:
        counters[0] += 1
    g = scratch[S_G:S_G + 3]
    cd = scratch[S_CD:S_CD + 3]
    flow_drive(w, f, path, t_next, frozen, pose0, zn, g, cd, scratch)
    for i in range(3):
        vn[i] = (v[i] + 0.5 * h * (a[i] + g[i])) / (1.0 + 0.5 * h * cd[i])
        an[i] = g[i] - cd[i] * vn[i]
    amax = f[F_AMAX]
    if amax > 0.0:
        over = False
        for i in range(3):
            if abs(an[i]) > amax:
                over = True
        if over:
            for i in range(3):
                an[i] = min(max(an[i], -amax), amax)
                vn[i] = v[i] + 0.5 * h * (a[i] + an[i])
        brake_any = False
        need = scratch[S_NEED:S_NEED + 3]
        for i in range(3):
            d = f[F_STOP_HI + i] - zn[i] if vn[i] > 0.0 else zn[i] - f[F_STOP_LO + i]
            need[i] = min(vn[i] * vn[i] / (2.0 * max(d, 1e-9)), abs(vn[i]) / h)
            sg = 1.0 if vn[i] > 0.0 else (-1.0 if vn[i] < 0.0 else 0.0)
            if f[F_ACTIVE + i] != 0.0 and need[i] > 0.5 * amax and sg * an[i] > -need[i]:
                brake_any = True
        if brake_any:
            for i in range(3):
                sg = 1.0 if vn[i] > 0.0 else (-1.0 if vn[i] < 0.0 else 0.0)
                if f[F_ACTIVE + i] != 0.0 and need[i] > 0.5 * amax and sg * an[i] > -need[i]:
                    an[i] = -sg * need[i]
                vn[i] = v[i] + 0.5 * h * (a[i] + an[i])
            counters[1] += 1
    for i in range(3):
        if hit[i] != 0.0:
            vn[i] = 0.0
        if f[F_ACTIVE + i] == 0.0:
            zn[i] = 0.0
            vn[i] = 0.0
            an[i] = 0.0


@njit(**JIT)
def flow_start(w, f, path, t0, z, v, settle_steps, a, counters):
    """``GradientFlow.reset``'s numbers: with ``settle_steps`` > 0 the flow first runs that many steps at
    the frozen pose X(t0) from (z, v) and stops there at rest; then a (3,) = the acceleration at t0,
    bounded.  z and v (3,) are updated in place."""
    scratch = np.zeros(S_SIZE)
    pose0 = np.zeros(9)
    path_point(path, t0, pose0)
    g = np.zeros(3)
    cd = np.zeros(3)
    zn = np.zeros(3)
    vn = np.zeros(3)
    an = np.zeros(3)
    if settle_steps > 0:
        flow_drive(w, f, path, t0, True, pose0, z, g, cd, scratch)
        for i in range(3):
            a[i] = g[i] - cd[i] * v[i]
        for _ in range(settle_steps):
            flow_advance(w, f, path, t0, True, pose0, z, v, a, zn, vn, an, counters, scratch)
            for i in range(3):
                z[i] = zn[i]
                v[i] = vn[i]
                a[i] = an[i]
        for i in range(3):
            v[i] = 0.0
    flow_drive(w, f, path, t0, False, pose0, z, g, cd, scratch)
    amax = f[F_AMAX]
    for i in range(3):
        a[i] = g[i] - cd[i] * v[i]
        if amax > 0.0:
            a[i] = min(max(a[i], -amax), amax)
        if f[F_ACTIVE + i] == 0.0:
            a[i] = 0.0


@njit(**JIT)
def flow_extend(w, f, path, Z, V, A, j0, j1, t0, k0, counters):
    """Rows j0 + 1 .. j1 of the flow's buffers Z, V, A (N, 3) from row j0: row j is grid node k0 + j, at
    t0 + (k0 + j) F_STEP (s)."""
    scratch = np.zeros(S_SIZE)
    pose0 = np.zeros(9)
    h = f[F_STEP]
    for j in range(j0, j1):
        flow_advance(w, f, path, t0 + (k0 + j + 1) * h, False, pose0, Z[j], V[j], A[j], Z[j + 1], V[j + 1], A[j + 1],
                     counters, scratch)


@njit(**JIT_INLINE)
def hermite_quintic(t, t0, h, p0, v0, a0, p1, v1, a1):
    """The quintic on [t0, t0 + h] matching position, velocity and acceleration at both ends (one
    coordinate): its value and first two time derivatives at t (twin of
    :func:`pkm_planner.redundancy.hermite_quintic`)."""
    s = (t - t0) / h
    V0 = v0 * h
    V1 = v1 * h
    A0 = a0 * h * h
    A1 = a1 * h * h
    dp = p1 - p0
    c3 = 10.0 * dp - 6.0 * V0 - 4.0 * V1 - 1.5 * A0 + 0.5 * A1
    c4 = -15.0 * dp + 8.0 * V0 + 7.0 * V1 + 1.5 * A0 - A1
    c5 = 6.0 * dp - 3.0 * (V0 + V1) - 0.5 * (A0 - A1)
    c2 = 0.5 * A0
    p = p0 + s * (V0 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dps = V0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    ddps = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return p, dps / h, ddps / (h * h)


@njit(**JIT)
def flow_sample_many(f, Z, V, A, k0, t0, ts, oZ, oV, oA):
    """``GradientFlow.sample`` at the times ts (s) from the buffers (row j = grid node k0 + j, every
    node needed already integrated) into oZ, oV, oA (N, 3).  Returns -1, or the index of the first
    time older than the kept history."""
    h = f[F_STEP]
    for n in range(ts.shape[0]):
        t = ts[n]
        if t <= t0:
            for i in range(3):
                oZ[n, i] = Z[0, i]
                oV[n, i] = 0.0
                oA[n, i] = 0.0
            if k0 != 0:
                return n
            continue
        u = (t - t0) / h
        k = int(math.floor(u))
        frac = u - k
        if frac < 1e-9 or frac > 1.0 - 1e-9:
            j = (k if frac < 1e-9 else k + 1) - k0
            if j < 0:
                return n
            for i in range(3):
                oZ[n, i] = Z[j, i]
                oV[n, i] = V[j, i]
                oA[n, i] = A[j, i]
            continue
        j = k - k0
        if j < 0:
            return n
        for i in range(3):
            oZ[n, i], oV[n, i], oA[n, i] = hermite_quintic(t, t0 + k * h, h, Z[j, i], V[j, i], A[j, i],
                                                          Z[j + 1, i], V[j + 1, i], A[j + 1, i])
    return -1
