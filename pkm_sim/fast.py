"""Compiled (numba) kernels of the dynamic model and of whole control steps.

The readable numpy reference is :mod:`pkm_sim.dynamics` and :mod:`pkm_sim.integrators`;
this module computes the same quantities (paper eq. 10-21) and is tested against them
(``tests/test_fast.py``).  It exploits the structure of the model:

* ``M`` (eq. 15) is block diagonal: three 3x3 chain blocks ``M_i`` and the constant
  platform diagonal ``M_N = diag(m_n, m_n, I_n)``;
* the two constraint rows of chain ``i`` (eq. 16) touch only its own coordinates
  (``G_i``, 2x3) and the platform pose (``P_i = [-I_2 | p_i]``, ``p_i = dg_i/dalpha``).

So the KKT system ``[[H, G^T], [G, 0]] [x; lam] = [f; c]`` (``H = M`` for the
accelerations and projections, ``H`` = the Newton matrix of a BDF step) is solved by
eliminating the chains onto the platform, a 3x3 system:

    W_i = H_i^-1 G_i^T,  E_i = (G_i W_i)^-1,  r_i = G_i H_i^-1 f_i - c_i,
    (H_N + sum_i P_i^T E_i P_i) x_N = f_N - sum_i P_i^T E_i r_i,
    lam_i = E_i (r_i + P_i x_N),  x_i = H_i^-1 f_i - W_i lam_i,

with a fallback to the dense 6x6 Schur complement ``G H^-1 G^T`` (LU) when a chain's
``G_i W_i`` is ill-conditioned (a locked chain at its type-I singularity).  A locked
chain (RRR, ``zeta_i = 0``) is one mechanism: its block is inverted on (theta_i, beta_i)
and padded with zeros, which is the exact elimination of the extra constraint row
``zeta_i = 0`` of :func:`pkm_sim.dynamics.lock_matrix`; the lock multiplier is the
residual of that zeta row.

A whole control step (``substeps`` RK4 steps of the index-1 KKT form, each followed by
the projection onto ``g = 0`` and ``G qd = 0``; or ``substeps`` BDF1/BDF2 steps of the
index-3 DAE with Newton) is one compiled call that reads and writes a preallocated
workspace: no allocation and no Python in the hot loop.  :class:`FastStepper` wraps it
for :class:`pkm_sim.Simulator`; :func:`pkm_sim.fast_batch.run_batch` runs many independent
closed-loop simulations on all cores.

JIT cache: compiled code is cached on disk outside the source tree, in
``$NUMBA_CACHE_DIR`` if set, else ``<venv>/var/numba-cache`` in a writable virtual
environment, else ``$XDG_CACHE_HOME/pkm_sim/numba`` (default ``~/.cache/pkm_sim/numba``).
Run :func:`pkm_sim.fast_warmup.warmup` once after installation (``python -m pkm_sim.fast_warmup``):
it compiles every kernel into that cache, so that a user's first run loads them (about 0.8 s,
most of it importing numba) instead of compiling them (about a minute).
The workspace layout is in :mod:`pkm_sim.fast_layout`, the stepper in
:mod:`pkm_sim.fast_stepper` (which imports this module; this module imports neither it nor
the batch runner and the warm-up built on it, so that the imports run one way).

Array conventions (float64): ``q``, ``qd`` (12,) in eq. 14 order
``[zeta1 theta1 beta1 | ... | x y alpha]`` (m, rad and rates); ``effort`` (6,) in the
actuator order of eq. 8 ``[theta1 theta2 theta3 zeta1 zeta2 zeta3]`` (N m, N; the
zeta entries of locked chains are ignored); ``wrench`` (3,) ``[Fx, Fy, Mz]``
(N, N, N m) on the platform at its centre.
"""
from __future__ import annotations

import math
import os
import zlib
from pathlib import Path
from typing import Any, Sequence

# the workspace offsets, by name: module globals, so compile-time constants in the kernels
from .fast_layout import (
    BLK_BB, BLK_BT, BLK_BZ, BLK_SIZE, BLK_TB, BLK_TT, BLK_TZ, BLK_ZB, BLK_ZT, BLK_ZZ, C_DENSE_TOL, C_DT,
    C_FTOL, C_HSHIFT, C_MAXIT, C_METHOD, C_MREF, C_PMAXIT, C_PTOL, C_SUB, C_XTOL, E_SIZE, E_XX, E_XY, E_YX,
    E_YY, FAST_INTEGRATORS, FR_G, GC_SIZE, G_XB, G_XT, G_XZ, G_YB, G_YT, G_YZ, HN_A, HN_X, HN_Y, K_A1,
    K_A2, K_A3, K_A4, K_V2, K_V3, N_AA, N_AX, N_AY, N_XA, N_XX, N_XY, N_YA, N_YX, N_YY, PT_AA, PT_OK,
    PT_SIZE, PT_XA, PT_YA, P_AX, P_AY, P_CG, P_CTB, P_CZB, P_CZT, P_H, P_IN, P_L2, P_L3, P_LOCK, P_LOCKPOS,
    P_MBB, P_MN, P_MTT, P_MZZ, P_NLOCK, P_SG, Q_ALPHA, Q_BETA, Q_THETA, Q_X, Q_Y, Q_ZETA, ROW_X, ROW_Y, S0,
    STATUS_TEXT, ST_DETA, ST_EFF, ST_FLAST, ST_ITERS, ST_LAM, ST_MEMQ, ST_MEMQD, ST_NMEM, ST_Q, ST_QD,
    ST_QDD, ST_RESG, ST_RESV, ST_SIZE, ST_STATUS, ST_T, ST_TYPE1, ST_WR, TRIG_COS_ALPHA_GAMMA,
    TRIG_COS_BETA, TRIG_COS_THETA, TRIG_SIN_ALPHA_GAMMA, TRIG_SIN_BETA, TRIG_SIN_THETA, TRIG_SIZE, WC_BX,
    WC_BY, WC_SIZE, WC_TX, WC_TY, WC_ZX, WC_ZY, W_B, W_BK, W_C, W_COS_ALPHA, W_CV, W_D, W_DENSE, W_E, W_F,
    W_FR, W_G, W_GC, W_HI, W_HN, W_JB, W_K, W_LAM, W_M, W_MU, W_NI, W_P, W_PIV, W_PSQ, W_PSU, W_QDS, W_QS,
    W_S, W_SCR, W_SIN_ALPHA, W_SIZE, W_TAU, W_TL, W_TQ, W_TRIG, W_U, W_VALID, W_WC, W_X, W_ZL, W_ZQ,
)
from .fast_layout import LAYOUT_FINGERPRINT, as_robot, default_cache_dir, kernel_vector, pack_params

if not os.environ.get("NUMBA_CACHE_DIR"):
    os.environ["NUMBA_CACHE_DIR"] = str(default_cache_dir())

import numba  # after NUMBA_CACHE_DIR is set
import numpy as np
from numba import njit

if not numba.config.CACHE_DIR:  # numba was imported before us: use the same folder
    numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]

from .errors import ConvergenceError

__all__ = [
    "FAST_INTEGRATORS", "cache_dir", "backend_fingerprint", "package_cache_dir",
    "model_terms", "mass_matrix", "bias_forces", "constraints", "constraint_jacobian", "constraint_bias",
    "accelerations", "pack_params", "step_kernel", "load_kernel", "jit_kernels",
    "dense_terms", "pid_update", "wrap_angle", "batch_kernel", "ANTIWINDUP_CODE", "JIT", "JIT_INLINE", "njit",
    "normalized_det", "det3", "solve3", "type1_of_chain", "inverse_dynamics_kernel",
]

#: numba options of every kernel of the compiled backend (this module and the fast_* modules built on it).
JIT = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")
#: The same for the small per-chain and solve kernels called several times per step: inlined by numba
#: (LLVM does not inline across numba's per-function modules; a call with the array struct and its
#: reference counting costs ~10-15 % of a step).
JIT_INLINE = dict(JIT, inline="always")
_JIT = JIT
_JIT_INLINE = JIT_INLINE

def cache_dir() -> Path:
    """The folder of numba's on-disk cache used by this module."""
    return Path(numba.config.CACHE_DIR or os.environ["NUMBA_CACHE_DIR"])


# ================================================================ model terms
@njit(**_JIT_INLINE)
def _chain_constraint(w, i, oq, z, ct, st, cb, sb, cag, sag):
    """Compiled twin of chain i's rows of :func:`pkm_sim.dynamics.constraints` (eq. 16):
    g_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i) + l2 e(theta_i) + l3 e(beta_i)
    + h e(alpha + gamma_i + pi/2) - (x, y), with h e(alpha + gamma_i + pi/2) = h (-sin, cos)(alpha + gamma_i);
    (ct, st, cb, sb, cag, sag) = cos/sin of theta_i, beta_i, alpha + gamma_i (m) into W_G."""
    h = w[P_H]
    l2 = w[P_L2]
    l3 = w[P_L3]
    w[W_G + 2 * i + ROW_X] = w[P_AX + i] + z * w[P_CG + i] + l2 * ct + l3 * cb + h * sag - w[oq + Q_X]
    w[W_G + 2 * i + ROW_Y] = w[P_AY + i] + z * w[P_SG + i] + l2 * st + l3 * sb - h * cag - w[oq + Q_Y]


@njit(**_JIT_INLINE)
def _chain_terms(w, i, ca, sa, ad2, oq, oqd, want_b):
    """Compiled twin of chain i's parts of :func:`pkm_sim.dynamics.mass_matrix` (M_i, eq. 12),
    :func:`~pkm_sim.dynamics.bias_forces` (b_i, eq. 19), :func:`~pkm_sim.dynamics.constraints`
    and :func:`~pkm_sim.dynamics.constraint_jacobian` (eq. 16), at (q, qd) = (w[oq:], w[oqd:]),
    into w: the trig cache, M_i (eq. 12), G_i and p_i = dg_i/dalpha (Jacobian of eq. 16), g_i (eq. 16), -Gdot_i qd and, if
    ``want_b``, b_i (eq. 19).  ``ca``, ``sa`` = cos, sin alpha; ``ad2`` = alphadot^2."""
    h = w[P_H]
    l2 = w[P_L2]
    l3 = w[P_L3]
    cg = w[P_CG + i]
    sg = w[P_SG + i]
    z = w[oq + 3 * i + Q_ZETA]
    th = w[oq + 3 * i + Q_THETA]
    be = w[oq + 3 * i + Q_BETA]
    thd = w[oqd + 3 * i + Q_THETA]
    bd = w[oqd + 3 * i + Q_BETA]
    ct = math.cos(th)
    st = math.sin(th)
    cb = math.cos(be)
    sb = math.sin(be)
    cag = ca * cg - sa * sg  # cos(alpha + gamma_i)
    sag = sa * cg + ca * sg  # sin(alpha + gamma_i)
    o = W_TRIG + TRIG_SIZE * i
    w[o + TRIG_COS_THETA] = ct
    w[o + TRIG_SIN_THETA] = st
    w[o + TRIG_COS_BETA] = cb
    w[o + TRIG_SIN_BETA] = sb
    w[o + TRIG_COS_ALPHA_GAMMA] = cag
    w[o + TRIG_SIN_ALPHA_GAMMA] = sag
    # eq. 12: M_i = [[mzz, czt sin(g - th), czb sin(g - be)], [., mtt, ctb cos(th - be)], [., ., mbb]]
    m12 = w[P_CZT] * (sg * ct - cg * st)
    m13 = w[P_CZB] * (sg * cb - cg * sb)
    m23 = w[P_CTB] * (ct * cb + st * sb)
    o = W_M + BLK_SIZE * i
    w[o + BLK_ZZ] = w[P_MZZ]
    w[o + BLK_ZT] = m12
    w[o + BLK_ZB] = m13
    w[o + BLK_TZ] = m12
    w[o + BLK_TT] = w[P_MTT]
    w[o + BLK_TB] = m23
    w[o + BLK_BZ] = m13
    w[o + BLK_BT] = m23
    w[o + BLK_BB] = w[P_MBB]
    # G_i (chain columns) and p_i = d g_i / d alpha = h (cos(alpha+g), sin(alpha+g))
    o = W_GC + GC_SIZE * i
    w[o + G_XZ] = cg
    w[o + G_XT] = -l2 * st
    w[o + G_XB] = -l3 * sb
    w[o + G_YZ] = sg
    w[o + G_YT] = l2 * ct
    w[o + G_YB] = l3 * cb
    w[W_P + 2 * i + ROW_X] = h * cag
    w[W_P + 2 * i + ROW_Y] = h * sag
    _chain_constraint(w, i, oq, z, ct, st, cb, sb, cag, sag)  # g_i (eq. 16)
    # -Gdot_i qd
    thd2 = thd * thd
    bd2 = bd * bd
    w[W_C + 2 * i + ROW_X] = l2 * thd2 * ct + l3 * bd2 * cb + h * ad2 * sag
    w[W_C + 2 * i + ROW_Y] = l2 * thd2 * st + l3 * bd2 * sb - h * ad2 * cag
    if want_b:
        stb = st * cb - ct * sb  # sin(theta - beta)
        w[W_B + 3 * i + Q_ZETA] = -w[P_CZT] * (cg * ct + sg * st) * thd2 - w[P_CZB] * (cg * cb + sg * sb) * bd2
        w[W_B + 3 * i + Q_THETA] = w[P_CTB] * stb * bd2
        w[W_B + 3 * i + Q_BETA] = -w[P_CTB] * stb * thd2


@njit(**_JIT_INLINE)
def _platform_terms(w, ca, sa, want_b):
    """The platform's part of the terms: cos/sin alpha in the trig cache, b_N = 0, H_N = M_N."""
    w[W_COS_ALPHA] = ca
    w[W_SIN_ALPHA] = sa
    if want_b:
        w[W_B + Q_X] = 0.0
        w[W_B + Q_Y] = 0.0
        w[W_B + Q_ALPHA] = 0.0
    w[W_HN + HN_X] = w[P_MN]
    w[W_HN + HN_Y] = w[P_MN]
    w[W_HN + HN_A] = w[P_IN]


@njit(**_JIT)
def _terms(w, oq, oqd, want_b):
    """Structured terms at (q, qd) = (w[oq:oq+12], w[oqd:oqd+12]): M blocks (eq. 12),
    G_i and p_i (Jacobian of eq. 16), g (eq. 16), -Gdot qd, b (eq. 19) if ``want_b``,
    and the trig cache.  H := M (its inverse blocks in W_HI, platform in W_HN)."""
    al = w[oq + Q_ALPHA]
    ad = w[oqd + Q_ALPHA]
    ca = math.cos(al)
    sa = math.sin(al)
    for i in range(3):
        _chain_terms(w, i, ca, sa, ad * ad, oq, oqd, want_b)
    _platform_terms(w, ca, sa, want_b)

@njit(**_JIT_INLINE)
def _qd_terms(w, oqd, want_b):
    """-Gdot qd and b for a new qd at the configuration of the last :func:`_terms` (trig cache)."""
    h = w[P_H]
    l2 = w[P_L2]
    l3 = w[P_L3]
    ad = w[oqd + Q_ALPHA]
    ad2 = ad * ad
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        ct = w[o + TRIG_COS_THETA]
        st = w[o + TRIG_SIN_THETA]
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        cag = w[o + TRIG_COS_ALPHA_GAMMA]
        sag = w[o + TRIG_SIN_ALPHA_GAMMA]
        thd = w[oqd + 3 * i + Q_THETA]
        bd = w[oqd + 3 * i + Q_BETA]
        thd2 = thd * thd
        bd2 = bd * bd
        w[W_C + 2 * i + ROW_X] = l2 * thd2 * ct + l3 * bd2 * cb + h * ad2 * sag
        w[W_C + 2 * i + ROW_Y] = l2 * thd2 * st + l3 * bd2 * sb - h * ad2 * cag
        if want_b:
            cg = w[P_CG + i]
            sg = w[P_SG + i]
            stb = st * cb - ct * sb
            w[W_B + 3 * i + Q_ZETA] = -w[P_CZT] * (cg * ct + sg * st) * thd2 - w[P_CZB] * (cg * cb + sg * sb) * bd2
            w[W_B + 3 * i + Q_THETA] = w[P_CTB] * stb * bd2
            w[W_B + 3 * i + Q_BETA] = -w[P_CTB] * stb * thd2


@njit(**_JIT)
def _invert_blocks(w, src):
    """W_HI := inverse of the 3x3 chain blocks at w[src:] (general matrices); locked chains
    are inverted on (theta, beta) and padded with zeros.  Returns 0, or 2 if singular."""
    for i in range(3):
        o = src + BLK_SIZE * i
        d = W_HI + BLK_SIZE * i
        if w[P_LOCK + i] != 0.0:
            a = w[o + BLK_TT]
            b = w[o + BLK_TB]
            c = w[o + BLK_BT]
            e = w[o + BLK_BB]
            det = a * e - b * c
            if det == 0.0 or not math.isfinite(det):
                return 2
            inv = 1.0 / det
            w[d + BLK_ZZ] = 0.0
            w[d + BLK_ZT] = 0.0
            w[d + BLK_ZB] = 0.0
            w[d + BLK_TZ] = 0.0
            w[d + BLK_TT] = e * inv
            w[d + BLK_TB] = -b * inv
            w[d + BLK_BZ] = 0.0
            w[d + BLK_BT] = -c * inv
            w[d + BLK_BB] = a * inv
        else:
            a00 = w[o + BLK_ZZ]
            a01 = w[o + BLK_ZT]
            a02 = w[o + BLK_ZB]
            a10 = w[o + BLK_TZ]
            a11 = w[o + BLK_TT]
            a12 = w[o + BLK_TB]
            a20 = w[o + BLK_BZ]
            a21 = w[o + BLK_BT]
            a22 = w[o + BLK_BB]
            c00 = a11 * a22 - a12 * a21
            c01 = a12 * a20 - a10 * a22
            c02 = a10 * a21 - a11 * a20
            det = a00 * c00 + a01 * c01 + a02 * c02
            if det == 0.0 or not math.isfinite(det):
                return 2
            inv = 1.0 / det
            w[d + BLK_ZZ] = c00 * inv
            w[d + BLK_ZT] = (a02 * a21 - a01 * a22) * inv
            w[d + BLK_ZB] = (a01 * a12 - a02 * a11) * inv
            w[d + BLK_TZ] = c01 * inv
            w[d + BLK_TT] = (a00 * a22 - a02 * a20) * inv
            w[d + BLK_TB] = (a02 * a10 - a00 * a12) * inv
            w[d + BLK_BZ] = c02 * inv
            w[d + BLK_BT] = (a01 * a20 - a00 * a21) * inv
            w[d + BLK_BB] = (a00 * a11 - a01 * a10) * inv
    return 0


@njit(**_JIT)
def _prepare(w):
    """Factor the KKT matrix [[H, G^T], [G, 0]] from W_HI, W_HN, W_GC, W_P (see module doc).
    Returns 0, or 2 if singular."""
    dense = False
    for i in range(3):
        oh = W_HI + BLK_SIZE * i
        og = W_GC + GC_SIZE * i
        ow = W_WC + WC_SIZE * i
        for r in range(3):
            for c in range(2):
                w[ow + 2 * r + c] = (w[oh + 3 * r] * w[og + 3 * c] + w[oh + 3 * r + 1] * w[og + 3 * c + 1]
                                     + w[oh + 3 * r + 2] * w[og + 3 * c + 2])
        d00 = w[og + G_XZ] * w[ow + WC_ZX] + w[og + G_XT] * w[ow + WC_TX] + w[og + G_XB] * w[ow + WC_BX]
        d01 = w[og + G_XZ] * w[ow + WC_ZY] + w[og + G_XT] * w[ow + WC_TY] + w[og + G_XB] * w[ow + WC_BY]
        d10 = w[og + G_YZ] * w[ow + WC_ZX] + w[og + G_YT] * w[ow + WC_TX] + w[og + G_YB] * w[ow + WC_BX]
        d11 = w[og + G_YZ] * w[ow + WC_ZY] + w[og + G_YT] * w[ow + WC_TY] + w[og + G_YB] * w[ow + WC_BY]
        det = d00 * d11 - d01 * d10
        scale = abs(d00) + abs(d11) + abs(d01) + abs(d10)
        if not abs(det) > w[C_DENSE_TOL] * scale * scale:
            dense = True
            continue
        inv = 1.0 / det
        oe = W_E + E_SIZE * i
        w[oe + E_XX] = d11 * inv
        w[oe + E_XY] = -d01 * inv
        w[oe + E_YX] = -d10 * inv
        w[oe + E_YY] = d00 * inv
    w[W_DENSE] = 1.0 if dense else 0.0
    if dense:
        return _prepare_dense(w)
    # N = H_N + sum_i P_i^T E_i P_i, P_i = [-I | p_i]
    n00 = w[W_HN + HN_X]
    n11 = w[W_HN + HN_Y]
    n22 = w[W_HN + HN_A]
    n01 = 0.0
    n10 = 0.0
    n02 = 0.0
    n20 = 0.0
    n12 = 0.0
    n21 = 0.0
    for i in range(3):
        oe = W_E + E_SIZE * i
        e00 = w[oe + E_XX]
        e01 = w[oe + E_XY]
        e10 = w[oe + E_YX]
        e11 = w[oe + E_YY]
        p0 = w[W_P + 2 * i + ROW_X]
        p1 = w[W_P + 2 * i + ROW_Y]
        n00 += e00
        n01 += e01
        n10 += e10
        n11 += e11
        n02 -= e00 * p0 + e01 * p1
        n12 -= e10 * p0 + e11 * p1
        n20 -= p0 * e00 + p1 * e10
        n21 -= p0 * e01 + p1 * e11
        n22 += p0 * (e00 * p0 + e01 * p1) + p1 * (e10 * p0 + e11 * p1)
    c00 = n11 * n22 - n12 * n21
    c01 = n12 * n20 - n10 * n22
    c02 = n10 * n21 - n11 * n20
    det = n00 * c00 + n01 * c01 + n02 * c02
    if det == 0.0 or not math.isfinite(det):
        return 2
    inv = 1.0 / det
    o = W_NI
    w[o + N_XX] = c00 * inv
    w[o + N_XY] = (n02 * n21 - n01 * n22) * inv
    w[o + N_XA] = (n01 * n12 - n02 * n11) * inv
    w[o + N_YX] = c01 * inv
    w[o + N_YY] = (n00 * n22 - n02 * n20) * inv
    w[o + N_YA] = (n02 * n10 - n00 * n12) * inv
    w[o + N_AX] = c02 * inv
    w[o + N_AY] = (n01 * n20 - n00 * n21) * inv
    w[o + N_AA] = (n00 * n11 - n01 * n10) * inv
    return 0


@njit(**_JIT)
def _prepare_dense(w):
    """Dense fallback: LU (partial pivoting) of S = G H^-1 G^T (6x6)."""
    for ri in range(3):
        for r in range(2):
            row = 2 * ri + r
            pr0 = -1.0 if r == 0 else 0.0
            pr1 = 0.0 if r == 0 else -1.0
            pr2 = w[W_P + 2 * ri + r]
            for cj in range(3):
                for c in range(2):
                    col = 2 * cj + c
                    pc0 = -1.0 if c == 0 else 0.0
                    pc1 = 0.0 if c == 0 else -1.0
                    pc2 = w[W_P + 2 * cj + c]
                    s = pr0 * pc0 / w[W_HN + HN_X] + pr1 * pc1 / w[W_HN + HN_Y] + pr2 * pc2 / w[W_HN + HN_A]
                    if ri == cj:
                        og = W_GC + GC_SIZE * ri + 3 * r  # row r (x, y) of G_i, columns in q order
                        ow = W_WC + WC_SIZE * ri
                        s += (w[og + Q_ZETA] * w[ow + WC_ZX + c] + w[og + Q_THETA] * w[ow + WC_TX + c]
                              + w[og + Q_BETA] * w[ow + WC_BX + c])
                    w[W_S + 6 * row + col] = s
    for k in range(6):
        p = k
        big = abs(w[W_S + 7 * k])
        for r in range(k + 1, 6):
            v = abs(w[W_S + 6 * r + k])
            if v > big:
                big = v
                p = r
        if big == 0.0 or not math.isfinite(big):
            return 2
        w[W_PIV + k] = p
        if p != k:
            for c in range(6):
                t = w[W_S + 6 * k + c]
                w[W_S + 6 * k + c] = w[W_S + 6 * p + c]
                w[W_S + 6 * p + c] = t
        piv = w[W_S + 7 * k]
        for r in range(k + 1, 6):
            f = w[W_S + 6 * r + k] / piv
            w[W_S + 6 * r + k] = f
            for c in range(k + 1, 6):
                w[W_S + 6 * r + c] -= f * w[W_S + 6 * k + c]
    return 0


@njit(**_JIT_INLINE)
def _solve(w, of, oc, ox, ol):
    """Solve [[H, G^T], [G, 0]] [x; lam] = [f; c] with the factors of :func:`_prepare`
    (f (12,) at w[of:], c (6,) at w[oc:]; x (12,) at w[ox:], lam (6,) at w[ol:]).
    x and lam must not overlap f or c."""
    if w[W_DENSE] != 0.0:
        _solve_dense(w, of, oc, ox, ol)
        return
    b0 = w[of + Q_X]
    b1 = w[of + Q_Y]
    b2 = w[of + Q_ALPHA]
    for i in range(3):
        # y_i = H_i^-1 f_i (into x), r_i = G_i y_i - c_i (into lam), platform right-hand side
        oh = W_HI + BLK_SIZE * i
        f0 = w[of + 3 * i + Q_ZETA]
        f1 = w[of + 3 * i + Q_THETA]
        f2 = w[of + 3 * i + Q_BETA]
        y0 = w[oh + BLK_ZZ] * f0 + w[oh + BLK_ZT] * f1 + w[oh + BLK_ZB] * f2
        y1 = w[oh + BLK_TZ] * f0 + w[oh + BLK_TT] * f1 + w[oh + BLK_TB] * f2
        y2 = w[oh + BLK_BZ] * f0 + w[oh + BLK_BT] * f1 + w[oh + BLK_BB] * f2
        og = W_GC + GC_SIZE * i
        r0 = w[og + G_XZ] * y0 + w[og + G_XT] * y1 + w[og + G_XB] * y2 - w[oc + 2 * i + ROW_X]
        r1 = w[og + G_YZ] * y0 + w[og + G_YT] * y1 + w[og + G_YB] * y2 - w[oc + 2 * i + ROW_Y]
        oe = W_E + E_SIZE * i
        v0 = w[oe + E_XX] * r0 + w[oe + E_XY] * r1
        v1 = w[oe + E_YX] * r0 + w[oe + E_YY] * r1
        b0 += v0
        b1 += v1
        b2 -= v0 * w[W_P + 2 * i + ROW_X] + v1 * w[W_P + 2 * i + ROW_Y]
        w[ox + 3 * i + Q_ZETA] = y0
        w[ox + 3 * i + Q_THETA] = y1
        w[ox + 3 * i + Q_BETA] = y2
        w[ol + 2 * i + ROW_X] = r0
        w[ol + 2 * i + ROW_Y] = r1
    # platform: (H_N + sum P^T E P) x_N = f_N - sum P^T E r, with P^T v = [-v0, -v1, p . v]
    xn0 = w[W_NI + N_XX] * b0 + w[W_NI + N_XY] * b1 + w[W_NI + N_XA] * b2
    xn1 = w[W_NI + N_YX] * b0 + w[W_NI + N_YY] * b1 + w[W_NI + N_YA] * b2
    xn2 = w[W_NI + N_AX] * b0 + w[W_NI + N_AY] * b1 + w[W_NI + N_AA] * b2
    for i in range(3):
        # lam_i = E_i (r_i + P_i x_N), x_i = y_i - W_i lam_i
        a0 = w[ol + 2 * i + ROW_X] - xn0 + w[W_P + 2 * i + ROW_X] * xn2
        a1 = w[ol + 2 * i + ROW_Y] - xn1 + w[W_P + 2 * i + ROW_Y] * xn2
        oe = W_E + E_SIZE * i
        l0 = w[oe + E_XX] * a0 + w[oe + E_XY] * a1
        l1 = w[oe + E_YX] * a0 + w[oe + E_YY] * a1
        ow = W_WC + WC_SIZE * i
        w[ox + 3 * i + Q_ZETA] -= w[ow + WC_ZX] * l0 + w[ow + WC_ZY] * l1
        w[ox + 3 * i + Q_THETA] -= w[ow + WC_TX] * l0 + w[ow + WC_TY] * l1
        w[ox + 3 * i + Q_BETA] -= w[ow + WC_BX] * l0 + w[ow + WC_BY] * l1
        w[ol + 2 * i + ROW_X] = l0
        w[ol + 2 * i + ROW_Y] = l1
    w[ox + Q_X] = xn0
    w[ox + Q_Y] = xn1
    w[ox + Q_ALPHA] = xn2


@njit(**_JIT)
def _solve_dense(w, of, oc, ox, ol):
    """Dense fallback of :func:`_solve`: S lam = G H^-1 f - c, x = H^-1 (f - G^T lam)."""
    s = W_SCR
    for i in range(3):
        oh = W_HI + BLK_SIZE * i
        for r in range(3):
            w[s + 3 * i + r] = (w[oh + 3 * r] * w[of + 3 * i + Q_ZETA] + w[oh + 3 * r + 1] * w[of + 3 * i + Q_THETA]
                                + w[oh + 3 * r + 2] * w[of + 3 * i + Q_BETA])
    yn0 = w[of + Q_X] / w[W_HN + HN_X]
    yn1 = w[of + Q_Y] / w[W_HN + HN_Y]
    yn2 = w[of + Q_ALPHA] / w[W_HN + HN_A]
    for i in range(3):
        for r in range(2):
            og = W_GC + GC_SIZE * i + 3 * r  # row r (x, y) of G_i, columns in q order
            v = (w[og + Q_ZETA] * w[s + 3 * i + Q_ZETA] + w[og + Q_THETA] * w[s + 3 * i + Q_THETA]
                 + w[og + Q_BETA] * w[s + 3 * i + Q_BETA])
            v += (-yn0 if r == 0 else -yn1) + w[W_P + 2 * i + r] * yn2
            w[ol + 2 * i + r] = v - w[oc + 2 * i + r]
    for k in range(6):  # forward substitution with the row swaps
        p = int(w[W_PIV + k])
        if p != k:
            t = w[ol + k]
            w[ol + k] = w[ol + p]
            w[ol + p] = t
        for r in range(k + 1, 6):
            w[ol + r] -= w[W_S + 6 * r + k] * w[ol + k]
    for k in range(5, -1, -1):
        v = w[ol + k]
        for cc in range(k + 1, 6):
            v -= w[W_S + 6 * k + cc] * w[ol + cc]
        w[ol + k] = v / w[W_S + 7 * k]
    fn0 = w[of + Q_X]
    fn1 = w[of + Q_Y]
    fn2 = w[of + Q_ALPHA]
    for i in range(3):
        l0 = w[ol + 2 * i + ROW_X]
        l1 = w[ol + 2 * i + ROW_Y]
        og = W_GC + GC_SIZE * i
        v0 = w[of + 3 * i + Q_ZETA] - (w[og + G_XZ] * l0 + w[og + G_YZ] * l1)
        v1 = w[of + 3 * i + Q_THETA] - (w[og + G_XT] * l0 + w[og + G_YT] * l1)
        v2 = w[of + 3 * i + Q_BETA] - (w[og + G_XB] * l0 + w[og + G_YB] * l1)
        oh = W_HI + BLK_SIZE * i
        for r in range(3):
            w[ox + 3 * i + r] = w[oh + 3 * r] * v0 + w[oh + 3 * r + 1] * v1 + w[oh + 3 * r + 2] * v2
        fn0 += l0
        fn1 += l1
        fn2 -= w[W_P + 2 * i + ROW_X] * l0 + w[W_P + 2 * i + ROW_Y] * l1
    w[ox + Q_X] = fn0 / w[W_HN + HN_X]
    w[ox + Q_Y] = fn1 / w[W_HN + HN_Y]
    w[ox + Q_ALPHA] = fn2 / w[W_HN + HN_A]


@njit(**_JIT_INLINE)
def _factor_chain(w, i, ca, sa, ad2, oq, oqd, want_b):
    """Chain i of :func:`_factor_m`: its terms (:func:`_chain_terms`), M_i^-1, W_i, E_i and
    its platform terms of P_i^T E_i P_i (in W_SCR); returns False if G_i W_i is
    ill-conditioned (the dense fallback's case)."""
    _chain_terms(w, i, ca, sa, ad2, oq, oqd, want_b)
    o = W_M + BLK_SIZE * i
    m11 = w[o + BLK_ZZ]
    m12 = w[o + BLK_ZT]
    m13 = w[o + BLK_ZB]
    m22 = w[o + BLK_TT]
    m23 = w[o + BLK_TB]
    m33 = w[o + BLK_BB]
    # M_i^-1 (symmetric); locked: on (theta, beta), zero-padded
    if w[P_LOCK + i] != 0.0:
        det = m22 * m33 - m23 * m23
        inv = 1.0 / det
        i00 = 0.0
        i01 = 0.0
        i02 = 0.0
        i11 = m33 * inv
        i12 = -m23 * inv
        i22 = m22 * inv
    else:
        a00 = m22 * m33 - m23 * m23
        a01 = m13 * m23 - m12 * m33
        a02 = m12 * m23 - m13 * m22
        det = m11 * a00 + m12 * a01 + m13 * a02
        inv = 1.0 / det
        i00 = a00 * inv
        i01 = a01 * inv
        i02 = a02 * inv
        i11 = (m11 * m33 - m13 * m13) * inv
        i12 = (m12 * m13 - m11 * m23) * inv
        i22 = (m11 * m22 - m12 * m12) * inv
    o = W_GC + GC_SIZE * i
    g00 = w[o + G_XZ]
    g01 = w[o + G_XT]
    g02 = w[o + G_XB]
    g10 = w[o + G_YZ]
    g11 = w[o + G_YT]
    g12 = w[o + G_YB]
    p0 = w[W_P + 2 * i + ROW_X]
    p1 = w[W_P + 2 * i + ROW_Y]
    # W_i = M_i^-1 G_i^T, D_i = G_i W_i, E_i = D_i^-1
    w00 = i00 * g00 + i01 * g01 + i02 * g02
    w01 = i00 * g10 + i01 * g11 + i02 * g12
    w10 = i01 * g00 + i11 * g01 + i12 * g02
    w11 = i01 * g10 + i11 * g11 + i12 * g12
    w20 = i02 * g00 + i12 * g01 + i22 * g02
    w21 = i02 * g10 + i12 * g11 + i22 * g12
    d00 = g00 * w00 + g01 * w10 + g02 * w20
    d01 = g00 * w01 + g01 * w11 + g02 * w21
    d11 = g10 * w01 + g11 * w11 + g12 * w21
    ddet = d00 * d11 - d01 * d01
    tr = d00 + d11
    ok = det > 0.0 and ddet > w[C_DENSE_TOL] * tr * tr
    dinv = 1.0 / ddet if ok else 0.0
    e00 = d11 * dinv
    e01 = -d01 * dinv
    e11 = d00 * dinv
    ep0 = e00 * p0 + e01 * p1
    ep1 = e01 * p0 + e11 * p1
    o = W_HI + BLK_SIZE * i
    w[o + BLK_ZZ] = i00
    w[o + BLK_ZT] = i01
    w[o + BLK_ZB] = i02
    w[o + BLK_TZ] = i01
    w[o + BLK_TT] = i11
    w[o + BLK_TB] = i12
    w[o + BLK_BZ] = i02
    w[o + BLK_BT] = i12
    w[o + BLK_BB] = i22
    o = W_WC + WC_SIZE * i
    w[o + WC_ZX] = w00
    w[o + WC_ZY] = w01
    w[o + WC_TX] = w10
    w[o + WC_TY] = w11
    w[o + WC_BX] = w20
    w[o + WC_BY] = w21
    o = W_E + E_SIZE * i
    w[o + E_XX] = e00
    w[o + E_XY] = e01
    w[o + E_YX] = e01
    w[o + E_YY] = e11
    o = W_SCR + PT_SIZE * i  # platform terms of P_i^T E_i P_i (12 scratch slots: 3 chains x 4)
    w[o + PT_XA] = ep0
    w[o + PT_YA] = ep1
    w[o + PT_AA] = p0 * ep0 + p1 * ep1
    w[o + PT_OK] = 1.0 if ok else 0.0
    return ok


@njit(**_JIT)
def _factor_m(w, oq, oqd, want_b):
    """_terms + _invert_blocks(M) + _prepare in one pass (H = M, symmetric): the terms
    at (q, qd) and the factors of [[M, G^T], [G, 0]].  Returns 0, or 2 if singular."""
    al = w[oq + Q_ALPHA]
    ad = w[oqd + Q_ALPHA]
    ca = math.cos(al)
    sa = math.sin(al)
    ad2 = ad * ad
    ok = True
    for i in range(3):
        if not _factor_chain(w, i, ca, sa, ad2, oq, oqd, want_b):
            ok = False
    _platform_terms(w, ca, sa, want_b)
    mn = w[P_MN]
    if not ok:
        for i in range(3):
            o = W_M + BLK_SIZE * i
            det = w[o + BLK_ZZ] * (w[o + BLK_TT] * w[o + BLK_BB] - w[o + BLK_TB] * w[o + BLK_BT])
            if w[P_LOCK + i] != 0.0:
                det = w[o + BLK_TT] * w[o + BLK_BB] - w[o + BLK_TB] * w[o + BLK_BT]
            if not det > 0.0:
                return 2
        w[W_DENSE] = 1.0
        return _prepare_dense(w)
    w[W_DENSE] = 0.0
    # N = M_N + sum_i P_i^T E_i P_i (symmetric)
    e0, e1, e2 = W_E, W_E + E_SIZE, W_E + 2 * E_SIZE  # E_i of the three chains
    t0, t1, t2 = W_SCR, W_SCR + PT_SIZE, W_SCR + 2 * PT_SIZE  # their platform terms
    n00 = mn + w[e0 + E_XX] + w[e1 + E_XX] + w[e2 + E_XX]
    n01 = w[e0 + E_XY] + w[e1 + E_XY] + w[e2 + E_XY]
    n11 = mn + w[e0 + E_YY] + w[e1 + E_YY] + w[e2 + E_YY]
    n02 = -(w[t0 + PT_XA] + w[t1 + PT_XA] + w[t2 + PT_XA])
    n12 = -(w[t0 + PT_YA] + w[t1 + PT_YA] + w[t2 + PT_YA])
    n22 = w[P_IN] + w[t0 + PT_AA] + w[t1 + PT_AA] + w[t2 + PT_AA]
    k00 = n11 * n22 - n12 * n12
    k01 = n02 * n12 - n01 * n22
    k02 = n01 * n12 - n02 * n11
    det = n00 * k00 + n01 * k01 + n02 * k02
    if not det > 0.0:
        return 2
    inv = 1.0 / det
    k11 = (n00 * n22 - n02 * n02) * inv
    k12 = (n02 * n01 - n00 * n12) * inv
    k22 = (n00 * n11 - n01 * n01) * inv
    k00 *= inv
    k01 *= inv
    k02 *= inv
    o = W_NI
    w[o + N_XX] = k00
    w[o + N_XY] = k01
    w[o + N_XA] = k02
    w[o + N_YX] = k01
    w[o + N_YY] = k11
    w[o + N_YA] = k12
    w[o + N_AX] = k02
    w[o + N_AY] = k12
    w[o + N_AA] = k22
    return 0


@njit(**_JIT)
def _lock_residuals(w, src, ox, ol, oo):
    """For locked chains: w[oo + i] = f_zeta_i - (M x)_zeta_i - (G^T lam)_zeta_i with
    f at w[src:] (the lock multiplier of the zeta row); 0 for active chains."""
    for i in range(3):
        if w[P_LOCK + i] == 0.0:
            w[oo + i] = 0.0
            continue
        om = W_M + BLK_SIZE * i
        og = W_GC + GC_SIZE * i
        v = w[src + 3 * i + Q_ZETA]
        for k in range(3):
            v -= w[om + k] * w[ox + 3 * i + k]
        v -= w[og + G_XZ] * w[ol + 2 * i + ROW_X] + w[og + G_YZ] * w[ol + 2 * i + ROW_Y]
        w[oo + i] = v


@njit(**_JIT)
def _accel(w, oq, oqd, oo):
    """Index-1 KKT accelerations (eq. 17 with G qdd = -Gdot qd) at (q, qd) into w[oo:oo+12]
    and the multipliers into w[W_LAM:]; tau + Q_ext must be in w[W_TAU:].  Status code."""
    if _factor_m(w, oq, oqd, True) != 0:
        return 2
    for k in range(12):
        w[W_F + k] = w[W_TAU + k] - w[W_B + k]
    _solve(w, W_F, W_C, oo, W_LAM)
    return 0


@njit(**_JIT)
def _set_tau(w, effort, wrench):
    """W_TAU := tau + Q_ext in q order; the applied effort/wrench into the state.  4 if not
    finite, 6 if of the wrong length."""
    if effort.shape[0] != 6 or wrench.shape[0] != 3:
        return 6
    for k in range(6):
        if not math.isfinite(effort[k]):
            return 4
    for k in range(3):
        if not math.isfinite(wrench[k]):
            return 4
    for i in range(3):
        fz = 0.0 if w[P_LOCK + i] != 0.0 else effort[3 + i]
        w[W_TAU + 3 * i + Q_ZETA] = fz
        w[W_TAU + 3 * i + Q_THETA] = effort[i]
        w[W_TAU + 3 * i + Q_BETA] = 0.0
        w[S0 + ST_EFF + i] = effort[i]
        w[S0 + ST_EFF + 3 + i] = fz
    for k in range(3):
        w[W_TAU + 9 + k] = wrench[k]
        w[S0 + ST_WR + k] = wrench[k]
    return 0


# ================================================================ projection
@njit(**_JIT)
def _max_abs_g(w):
    """max |g| over W_G (m); NaN if any entry is NaN."""
    res = 0.0
    for k in range(6):
        a = abs(w[W_G + k])
        if a > res or not a == a:
            res = a
    return res


@njit(**_JIT)
def _position_newton_step(w, oq):
    """q += dq with [[M, G^T], [G, 0]] [dq; nu] = [0; -g] (the factors and g in w): the
    minimum-norm step in the metric of M."""
    for k in range(12):
        w[W_F + k] = 0.0
    for k in range(6):
        w[W_CV + k] = -w[W_G + k]
    _solve(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[oq + k] += w[W_X + k]


@njit(**_JIT)
def _project(w):
    """Project the state q onto g(q) = 0 (Newton, minimum-norm steps in the metric of M) and
    qd onto G qd = 0 (M-orthogonal).  Leaves the terms and factors of the final q in w.
    Returns the status."""
    oq = S0 + ST_Q
    oqd = S0 + ST_QD
    it = 0
    maxit = int(w[C_PMAXIT])
    while True:
        st = _factor_m(w, oq, oqd, False)
        res = _max_abs_g(w)
        if not math.isfinite(res):
            return 3
        if st != 0:
            return 2
        if res <= w[C_PTOL]:
            break
        if it >= maxit:
            w[S0 + ST_RESG] = res
            return 5
        _position_newton_step(w, oq)
        it += 1
    # velocity: qd += dqd with [[M, G^T], [G, 0]] [dqd; nu] = [0; -G qd]
    _g_times(w, oqd, W_CV)
    for k in range(6):
        w[W_CV + k] = -w[W_CV + k]
    for k in range(12):
        w[W_F + k] = 0.0
    _solve(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[oqd + k] += w[W_X + k]
    return 0


@njit(**_JIT_INLINE)
def _g_times(w, ov, oo):
    """w[oo:oo+6] = G v, v (12,) at w[ov:]."""
    for i in range(3):
        og = W_GC + GC_SIZE * i
        p0 = w[W_P + 2 * i + ROW_X]
        p1 = w[W_P + 2 * i + ROW_Y]
        w[oo + 2 * i + ROW_X] = (w[og + G_XZ] * w[ov + 3 * i + Q_ZETA] + w[og + G_XT] * w[ov + 3 * i + Q_THETA]
                                 + w[og + G_XB] * w[ov + 3 * i + Q_BETA] - w[ov + Q_X] + p0 * w[ov + Q_ALPHA])
        w[oo + 2 * i + ROW_Y] = (w[og + G_YZ] * w[ov + 3 * i + Q_ZETA] + w[og + G_YT] * w[ov + 3 * i + Q_THETA]
                               + w[og + G_YB] * w[ov + 3 * i + Q_BETA] - w[ov + Q_Y] + p1 * w[ov + Q_ALPHA])


@njit(**_JIT_INLINE)
def det3(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """The determinant of the 3x3 matrix of rows (a00, a01, a02), (a10, ...), (a20, ...), by the first row."""
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@njit(**_JIT_INLINE)
def normalized_det(c0, s0, k0, c1, s1, k1, c2, s2, k2):
    """det(A) / (l3^3 h) (eq. 7; twin of :func:`pkm_sim.kinematics.det_A_normalized`) from the normalised
    rows [cos b_i, sin b_i, -cos(b_i - alpha - gamma_i)] (rows / l3, alpha column / h), given
    c_i = cos b_i, s_i = sin b_i and k_i = cos(b_i - alpha - gamma_i)."""
    return det3(c0, s0, -k0, c1, s1, -k1, c2, s2, -k2)


@njit(**_JIT_INLINE)
def type1_of_chain(w, i, sbt, cbg):
    """Chain i's type-I indicator (twin of :func:`pkm_sim.kinematics.type1_indicator`): the norm of its
    row of B (eq. 7) normalised (theta column / (l2 l3), zeta column / l3), zero only where that row
    vanishes (B loses rank): |sin(beta_i - theta_i)| for a locked chain, hypot(sin(beta_i - theta_i),
    cos(beta_i - gamma_i)) with an active slider (``sbt``, ``cbg``)."""
    if w[P_LOCK + i] != 0.0:
        return abs(sbt)
    return math.sqrt(sbt * sbt + cbg * cbg)


@njit(**_JIT)
def _finish(w):
    """Outputs of the state whose terms (at its q) are in w: det(A)/(l3^3 h) (:func:`normalized_det`),
    the type-I indicator (:func:`type1_of_chain`), max |g| and max |G qd| (the lock rows zeta_i = 0
    included)."""
    t0, t1, t2 = W_TRIG, W_TRIG + TRIG_SIZE, W_TRIG + 2 * TRIG_SIZE  # the three chains' trig
    w[S0 + ST_DETA] = normalized_det(
        w[t0 + TRIG_COS_BETA], w[t0 + TRIG_SIN_BETA],
        w[t0 + TRIG_COS_BETA] * w[t0 + TRIG_COS_ALPHA_GAMMA] + w[t0 + TRIG_SIN_BETA] * w[t0 + TRIG_SIN_ALPHA_GAMMA],
        w[t1 + TRIG_COS_BETA], w[t1 + TRIG_SIN_BETA],
        w[t1 + TRIG_COS_BETA] * w[t1 + TRIG_COS_ALPHA_GAMMA] + w[t1 + TRIG_SIN_BETA] * w[t1 + TRIG_SIN_ALPHA_GAMMA],
        w[t2 + TRIG_COS_BETA], w[t2 + TRIG_SIN_BETA],
        w[t2 + TRIG_COS_BETA] * w[t2 + TRIG_COS_ALPHA_GAMMA] + w[t2 + TRIG_SIN_BETA] * w[t2 + TRIG_SIN_ALPHA_GAMMA])
    r = 1e300
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        sbt = sb * w[o + TRIG_COS_THETA] - cb * w[o + TRIG_SIN_THETA]  # sin(beta_i - theta_i)
        cbg = cb * w[P_CG + i] + sb * w[P_SG + i]  # cos(beta_i - gamma_i)
        s = type1_of_chain(w, i, sbt, cbg)
        if s < r:
            r = s
    w[S0 + ST_TYPE1] = r
    res = 0.0
    for k in range(6):
        v = abs(w[W_G + k])
        if v > res:
            res = v
    _g_times(w, S0 + ST_QD, W_CV)
    vres = 0.0
    for k in range(6):
        v = abs(w[W_CV + k])
        if v > vres:
            vres = v
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            res = max(res, abs(w[S0 + ST_Q + 3 * i + Q_ZETA]))
            vres = max(vres, abs(w[S0 + ST_QD + 3 * i + Q_ZETA]))
    w[S0 + ST_RESG] = res
    w[S0 + ST_RESV] = vres


@njit(**_JIT)
def _constraints_at(w, oq):
    """W_G := g(q) (eq. 16) at q = w[oq:oq+12]; the terms and factors in w are left alone."""
    ca = math.cos(w[oq + Q_ALPHA])
    sa = math.sin(w[oq + Q_ALPHA])
    for i in range(3):
        cg = w[P_CG + i]
        sg = w[P_SG + i]
        th = w[oq + 3 * i + Q_THETA]
        be = w[oq + 3 * i + Q_BETA]
        _chain_constraint(w, i, oq, w[oq + 3 * i + Q_ZETA], math.cos(th), math.sin(th), math.cos(be), math.sin(be),
                          ca * cg - sa * sg, sa * cg + ca * sg)


@njit(**_JIT)
def _presolve_projection(w):
    """First Newton step of the position projection with the factors already in w (those of
    the last RK4 stage, O(h^2) away): a simplified Newton step that saves one factorization
    per step.  :func:`_project` then iterates with exact factors to the tolerance, so the
    end point is the reference's to round-off (|g| ~ 1e-11 before, the matrices differ by
    ~1e-5 relative)."""
    oq = S0 + ST_Q
    _constraints_at(w, oq)
    if _max_abs_g(w) > w[C_PTOL]:  # else already projected (or not finite: _project reports it)
        _position_newton_step(w, oq)


# ================================================================ kkt_rk4
@njit(**_JIT)
def _rk4_substep(w, h):
    """One classical RK4 step of length h (s) on the state (q, qd), then the projection."""
    oq = S0 + ST_Q
    oqd = S0 + ST_QD
    a1 = W_K + K_A1
    a2 = W_K + K_A2
    a3 = W_K + K_A3
    a4 = W_K + K_A4
    v2 = W_K + K_V2
    v3 = W_K + K_V3
    hh = 0.5 * h
    if w[W_VALID] != 0.0:  # stage 1 at the state: only the right-hand side changed
        for k in range(12):
            w[W_F + k] = w[W_TAU + k] - w[W_B + k]
        _solve(w, W_F, W_C, a1, W_LAM)
    elif _accel(w, oq, oqd, a1) != 0:
        return 2
    w[W_VALID] = 0.0
    for k in range(12):
        w[W_QS + k] = w[oq + k] + hh * w[oqd + k]
        w[v2 + k] = w[oqd + k] + hh * w[a1 + k]
    if _accel(w, W_QS, v2, a2) != 0:
        return 2
    for k in range(12):
        w[W_QS + k] = w[oq + k] + hh * w[v2 + k]
        w[v3 + k] = w[oqd + k] + hh * w[a2 + k]
    if _accel(w, W_QS, v3, a3) != 0:
        return 2
    for k in range(12):
        w[W_QS + k] = w[oq + k] + h * w[v3 + k]
        w[W_QDS + k] = w[oqd + k] + h * w[a3 + k]
    if _accel(w, W_QS, W_QDS, a4) != 0:
        return 2
    h6 = h / 6.0
    for k in range(12):
        w[oq + k] += h6 * (w[oqd + k] + 2.0 * w[v2 + k] + 2.0 * w[v3 + k] + w[W_QDS + k])
        w[oqd + k] += h6 * (w[a1 + k] + 2.0 * w[a2 + k] + 2.0 * w[a3 + k] + w[a4 + k])
    _presolve_projection(w)
    st = _project(w)
    if st == 0:  # b and -Gdot qd at the projected state: the factors of its q are in w already
        _qd_terms(w, oqd, True)
        w[W_VALID] = 1.0
    return st


@njit(**_JIT)
def _state_kkt(w):
    """qdd and lam (loop + lock multipliers) of the state from the KKT system, reusing the
    terms and factors already in w (those of the state, W_VALID)."""
    for k in range(12):
        w[W_F + k] = w[W_TAU + k] - w[W_B + k]
    _solve(w, W_F, W_C, S0 + ST_QDD, S0 + ST_LAM)
    _lock_residuals(w, W_F, S0 + ST_QDD, S0 + ST_LAM, W_MU)
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            w[S0 + ST_LAM + 6 + int(w[P_LOCKPOS + i])] = w[W_MU + i]


# ================================================================ BDF (index 3)
@njit(**_JIT)
def _bdf_residual(w, oz, ol, hb):
    """Step equations of the paper's BDF at z = (q at w[oz:], Lam at w[ol:]) into W_FR:
    F1 = M(q) (q - psi_q - hb psi_u) + hb^2 (b(q, u) - f) + G^T Lam, F2 = g(q), with
    u = (q - psi_q) / hb.  Locked chains: the zeta row is eliminated, its value is the
    lock multiplier (W_MU, scaled by hb^2).  Returns (max |scaled F|, |scaled F|^2);
    F1 rows are scaled by 1/diag(M) (constant)."""
    for k in range(12):
        w[W_U + k] = (w[oz + k] - w[W_PSQ + k]) / hb
        w[W_D + k] = w[oz + k] - w[W_PSQ + k] - hb * w[W_PSU + k]
    _terms(w, oz, W_U, True)
    hb2 = hb * hb
    fmax = 0.0
    f2 = 0.0
    fn0 = w[P_MN] * w[W_D + Q_X] - hb2 * w[W_TAU + Q_X]
    fn1 = w[P_MN] * w[W_D + Q_Y] - hb2 * w[W_TAU + Q_Y]
    fn2 = w[P_IN] * w[W_D + Q_ALPHA] - hb2 * w[W_TAU + Q_ALPHA]
    for i in range(3):
        om = W_M + BLK_SIZE * i
        og = W_GC + GC_SIZE * i
        l0 = w[ol + 2 * i + ROW_X]
        l1 = w[ol + 2 * i + ROW_Y]
        for r in range(3):
            k = 3 * i + r
            v = (w[om + 3 * r] * w[W_D + 3 * i + Q_ZETA] + w[om + 3 * r + 1] * w[W_D + 3 * i + Q_THETA]
                 + w[om + 3 * r + 2] * w[W_D + 3 * i + Q_BETA] + hb2 * (w[W_B + k] - w[W_TAU + k])
                 + w[og + r] * l0 + w[og + 3 + r] * l1)
            if r == 0 and w[P_LOCK + i] != 0.0:
                w[W_MU + i] = -v  # the lock row's multiplier balances the zeta row
                v = 0.0
            w[W_FR + k] = v
            s = v / w[om + 4 * r]  # diag(M) is constant
            f2 += s * s
            if abs(s) > fmax or not s == s:
                fmax = abs(s)
        fn0 -= l0
        fn1 -= l1
        fn2 += w[W_P + 2 * i + ROW_X] * l0 + w[W_P + 2 * i + ROW_Y] * l1
    w[W_FR + Q_X] = fn0
    w[W_FR + Q_Y] = fn1
    w[W_FR + Q_ALPHA] = fn2
    for k, d in ((9, P_MN), (10, P_MN), (11, P_IN)):
        s = w[W_FR + k] / w[d]
        f2 += s * s
        if abs(s) > fmax or not s == s:
            fmax = abs(s)
    for k in range(6):
        s = w[W_G + k]
        w[W_FR + FR_G + k] = s
        f2 += s * s
        if abs(s) > fmax or not s == s:
            fmax = abs(s)
    return fmax, f2


@njit(**_JIT)
def _bdf_jacobian(w, ol, hb):
    """Newton matrix of the step equations at the z of the last :func:`_bdf_residual`
    (analytic: M + d(M v)/dq + hb^2 db/dq + hb db/du + d(G^T Lam)/dq), factored."""
    hb2 = hb * hb
    h = w[P_H]
    l2 = w[P_L2]
    l3 = w[P_L3]
    czt = w[P_CZT]
    czb = w[P_CZB]
    ctb = w[P_CTB]
    daa = 0.0
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        ct = w[o + TRIG_COS_THETA]
        st = w[o + TRIG_SIN_THETA]
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        cag = w[o + TRIG_COS_ALPHA_GAMMA]
        sag = w[o + TRIG_SIN_ALPHA_GAMMA]
        cg = w[P_CG + i]
        sg = w[P_SG + i]
        vz = w[W_D + 3 * i + Q_ZETA]
        vt = w[W_D + 3 * i + Q_THETA]
        vb = w[W_D + 3 * i + Q_BETA]
        thd = w[W_U + 3 * i + Q_THETA]
        bd = w[W_U + 3 * i + Q_BETA]
        l0 = w[ol + 2 * i + ROW_X]
        l1 = w[ol + 2 * i + ROW_Y]
        cgt = cg * ct + sg * st  # cos(gamma - theta)
        cgb = cg * cb + sg * sb
        sgt = sg * ct - cg * st  # sin(gamma - theta)
        sgb = sg * cb - cg * sb
        ctb_ = ct * cb + st * sb  # cos(theta - beta)
        stb = st * cb - ct * sb  # sin(theta - beta)
        dzt = -czt * cgt
        dzb = -czb * cgb
        dtb = -ctb * stb
        om = W_M + BLK_SIZE * i
        oj = W_JB + BLK_SIZE * i
        for k in range(9):
            w[oj + k] = w[om + k]
        # d(M v)/dq, v = q - psi_q - hb psi_u (columns theta, beta)
        w[oj + BLK_ZT] += dzt * vt
        w[oj + BLK_TT] += dzt * vz + dtb * vb
        w[oj + BLK_BT] += dtb * vt
        w[oj + BLK_ZB] += dzb * vb
        w[oj + BLK_TB] += -dtb * vb
        w[oj + BLK_BB] += dzb * vz - dtb * vt
        # hb^2 db/dq + hb db/du (du/dq = I / hb)
        w[oj + BLK_ZT] += hb2 * (-czt * sgt * thd * thd) + hb * (-2.0 * czt * cgt * thd)
        w[oj + BLK_ZB] += hb2 * (-czb * sgb * bd * bd) + hb * (-2.0 * czb * cgb * bd)
        w[oj + BLK_TT] += hb2 * (ctb * ctb_ * bd * bd)
        w[oj + BLK_TB] += hb2 * (-ctb * ctb_ * bd * bd) + hb * (2.0 * ctb * stb * bd)
        w[oj + BLK_BT] += hb2 * (-ctb * ctb_ * thd * thd) + hb * (-2.0 * ctb * stb * thd)
        w[oj + BLK_BB] += hb2 * (ctb * ctb_ * thd * thd)
        # d(G^T Lam)/dq
        w[oj + BLK_TT] += -l2 * (ct * l0 + st * l1)
        w[oj + BLK_BB] += -l3 * (cb * l0 + sb * l1)
        daa += h * (-sag * l0 + cag * l1)
    if _invert_blocks(w, W_JB) != 0:
        return 2
    w[W_HN + HN_X] = w[P_MN]
    w[W_HN + HN_Y] = w[P_MN]
    w[W_HN + HN_A] = w[P_IN] + daa
    return _prepare(w)


@njit(**_JIT)
def _bdf_substep(w, h, order_max):
    """One BDF step (order 1, or 2 once a previous step is in memory) of length h (s) of
    the index-3 DAE (eq. 21); Newton with the analytic Jacobian and a backtracking line
    search on the scaled residual.  Returns (status, Newton iterations)."""
    oq = S0 + ST_Q
    oqd = S0 + ST_QD
    oqdd = S0 + ST_QDD
    olam = S0 + ST_LAM
    two = order_max == 2 and w[S0 + ST_NMEM] > 0.0
    if two:
        beta0 = 2.0 / 3.0
        for k in range(12):
            w[W_PSQ + k] = (4.0 * w[oq + k] - w[S0 + ST_MEMQ + k]) / 3.0
            w[W_PSU + k] = (4.0 * w[oqd + k] - w[S0 + ST_MEMQD + k]) / 3.0
    else:
        beta0 = 1.0
        for k in range(12):
            w[W_PSQ + k] = w[oq + k]
            w[W_PSU + k] = w[oqd + k]
    hb = h * beta0
    hb2 = hb * hb
    for k in range(12):  # Taylor predictor
        w[W_ZQ + k] = w[oq + k] + h * w[oqd + k] + 0.5 * h * h * w[oqdd + k]
    for k in range(6):
        w[W_ZL + k] = hb2 * w[olam + k]
    ftol = w[C_FTOL]
    xtol = w[C_XTOL]
    mref = w[C_MREF]
    maxit = int(w[C_MAXIT])
    fmax, f2 = _bdf_residual(w, W_ZQ, W_ZL, hb)
    it = 0
    converged = fmax <= ftol
    while not converged:
        if it >= maxit or not math.isfinite(f2):
            return 1, it
        if _bdf_jacobian(w, W_ZL, hb) != 0:
            return 2, it
        for k in range(12):
            w[W_FR + k] = -w[W_FR + k]
        for k in range(6):
            w[W_FR + FR_G + k] = -w[W_FR + FR_G + k]
        _solve(w, W_FR, W_FR + FR_G, W_X, W_LAM)
        it += 1
        t = 1.0
        accepted = False
        for _ in range(40):
            for k in range(12):
                w[W_TQ + k] = w[W_ZQ + k] + t * w[W_X + k]
            for k in range(6):
                w[W_TL + k] = w[W_ZL + k] + t * w[W_LAM + k]
            fm_try, f2_try = _bdf_residual(w, W_TQ, W_TL, hb)
            if f2_try < f2 or fm_try <= ftol:
                accepted = True
                break
            t *= 0.5
        if not accepted:
            return 1, it
        inc = 0.0
        for k in range(12):
            w[W_ZQ + k] = w[W_TQ + k]
            inc = max(inc, abs(t * w[W_X + k]))
        for k in range(6):
            w[W_ZL + k] = w[W_TL + k]
            inc = max(inc, abs(t * w[W_LAM + k]) / mref)
        fmax = fm_try
        f2 = f2_try
        converged = fmax <= ftol or (inc <= xtol and fmax <= 1e3 * ftol)
    # accept: history, then the new state (the terms in w are those of the final z)
    if order_max == 2:
        for k in range(12):
            w[S0 + ST_MEMQ + k] = w[oq + k]
            w[S0 + ST_MEMQD + k] = w[oqd + k]
        w[S0 + ST_NMEM] = 1.0
    for k in range(12):
        w[oq + k] = w[W_ZQ + k]
        w[oqd + k] = w[W_U + k]
        w[oqdd + k] = (w[W_U + k] - w[W_PSU + k]) / hb
    for k in range(6):
        w[olam + k] = w[W_ZL + k] / hb2
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            w[olam + 6 + int(w[P_LOCKPOS + i])] = w[W_MU + i] / hb2
    return 0, it


@njit(**_JIT)
def _shift_history(w, h):
    """BDF2 history as if the new held force had acted over it (the reference's
    ``BDFIndex3._shift_history``): qdd jumps by da = [[M, G^T], [G, 0]]^-1 [f - f_last; 0]
    at a zero-order-hold jump, so the past point moves to (q_-1 + h^2/2 da, qd_-1 - h da)."""
    jump = False
    for k in range(12):
        w[W_F + k] = w[W_TAU + k] - w[S0 + ST_FLAST + k]
        if w[W_F + k] != 0.0:
            jump = True
    if not jump:
        return 0
    w[W_VALID] = 0.0
    if _factor_m(w, S0 + ST_Q, S0 + ST_QD, False) != 0:
        return 2
    for k in range(6):
        w[W_CV + k] = 0.0
    _solve(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[S0 + ST_MEMQ + k] += 0.5 * h * h * w[W_X + k]
        w[S0 + ST_MEMQD + k] -= h * w[W_X + k]
    return 0


# ================================================================ one control step
@njit(**_JIT)
def step_kernel(w, effort, wrench):
    """One control period w[C_DT] (s) of the configured integrator under the held effort
    (6,) and wrench (3,).  Updates the state block of w; returns the status (0 ok).  On
    failure the state block is restored unchanged."""
    oq = S0 + ST_Q
    for k in range(ST_SIZE):
        w[W_BK + k] = w[S0 + k]
    st = _set_tau(w, effort, wrench)
    method = int(w[C_METHOD])
    n = int(w[C_SUB])
    h = w[C_DT] / n
    iters = 0
    if method != 0:
        w[W_VALID] = 0.0
    if st == 0 and method == 2 and w[C_HSHIFT] != 0.0 and w[S0 + ST_NMEM] > 0.0:
        st = _shift_history(w, h)
    if st == 0:
        for _ in range(n):
            if method == 0:
                st = _rk4_substep(w, h)
            else:
                st, it = _bdf_substep(w, h, method)
                iters += it
            if st != 0:
                break
    if st == 0:
        if method == 0:
            _state_kkt(w)
        _finish(w)
        for k in range(ST_QD + 12 + 12 + 9 - ST_Q):  # q, qd, qdd, lam
            if not math.isfinite(w[oq + k]):
                st = 3
    if st != 0:
        for k in range(ST_SIZE):
            w[S0 + k] = w[W_BK + k]
        w[W_VALID] = 0.0
        return st
    w[S0 + ST_T] = w[W_BK + ST_T] + w[C_DT]
    for k in range(12):
        w[S0 + ST_FLAST + k] = w[W_TAU + k]
    w[S0 + ST_ITERS] = iters
    w[S0 + ST_STATUS] = 0.0
    return 0


@njit(**_JIT)
def step_out_kernel(w, effort, wrench, pool, row):
    """:func:`step_kernel`, then (on success) the new state block copied into pool[row]."""
    st = step_kernel(w, effort, wrench)
    if st == 0:
        for k in range(ST_SIZE):
            pool[row, k] = w[S0 + k]
    return st


@njit(**_JIT)
def load_kernel(w, t, q, qd, qdd, lam, memq, memqd, nmem, flast, use_flast, effort, wrench, compute_kkt):
    """Load a state into w.  With ``compute_kkt`` qdd and lam are recomputed from the KKT
    system under effort/wrench (an integrator's initial state, with the BDF2 past point),
    else taken as given (lam: 6 + n_locked).  f_last is ``flast`` if ``use_flast``, else the
    force of effort/wrench.  Returns the status."""
    st = _set_tau(w, effort, wrench)
    if st != 0:
        return st
    w[S0 + ST_T] = t
    for k in range(12):
        w[S0 + ST_FLAST + k] = flast[k] if use_flast else w[W_TAU + k]
        w[S0 + ST_Q + k] = q[k]
        w[S0 + ST_QD + k] = qd[k]
        w[S0 + ST_MEMQ + k] = memq[k]
        w[S0 + ST_MEMQD + k] = memqd[k]
    w[S0 + ST_NMEM] = nmem
    if _factor_m(w, S0 + ST_Q, S0 + ST_QD, True) != 0:
        return 2
    w[W_VALID] = 1.0  # the terms and factors in w are those of the state
    if compute_kkt:
        _state_kkt(w)
        if int(w[C_METHOD]) == 2:  # backward Taylor past point for the first BDF2 step
            h = w[C_DT] / w[C_SUB]
            for k in range(12):
                w[S0 + ST_MEMQ + k] = q[k] - h * qd[k] + 0.5 * h * h * w[S0 + ST_QDD + k]
                w[S0 + ST_MEMQD + k] = qd[k] - h * w[S0 + ST_QDD + k]
            w[S0 + ST_NMEM] = 1.0
    else:
        for k in range(12):
            w[S0 + ST_QDD + k] = qdd[k]
        for k in range(9):
            w[S0 + ST_LAM + k] = lam[k] if k < lam.size else 0.0
    _finish(w)
    w[S0 + ST_ITERS] = 0.0
    w[S0 + ST_STATUS] = 0.0
    return 0


# ================================================================ dense wrappers
@njit(**_JIT)
def dense_terms(w, q, qd, M, b, G, gdq, g):
    """Compiled twin of :func:`pkm_sim.dynamics.mass_matrix` (M, 12x12, eq. 15),
    :func:`~pkm_sim.dynamics.bias_forces` (b, 12, eq. 19), :func:`~pkm_sim.dynamics.constraint_jacobian`
    (G, 6x12), :func:`~pkm_sim.dynamics.constraint_bias` (Gdot qd, 6) and
    :func:`~pkm_sim.dynamics.constraints` (g, 6, eq. 16) at q, qd (12,), written into the
    preallocated float64 arrays from the structured terms; ``w`` a
    workspace of :func:`pack_params` (its scratch is overwritten).  :func:`model_terms` is
    the allocating version; this is for hot loops (pkm_control's feed-forward)."""
    for k in range(12):
        w[W_QS + k] = q[k]
        w[W_QDS + k] = qd[k]
    _terms(w, W_QS, W_QDS, True)
    for r in range(12):
        b[r] = w[W_B + r]
        for c in range(12):
            M[r, c] = 0.0
    for r in range(6):
        g[r] = w[W_G + r]
        gdq[r] = -w[W_C + r]
        for c in range(12):
            G[r, c] = 0.0
    for i in range(3):
        for r in range(3):
            for c in range(3):
                M[3 * i + r, 3 * i + c] = w[W_M + 9 * i + 3 * r + c]
        for r in range(2):
            for c in range(3):
                G[2 * i + r, 3 * i + c] = w[W_GC + 6 * i + 3 * r + c]
        G[2 * i, 9] = -1.0
        G[2 * i + 1, 10] = -1.0
        G[2 * i, 11] = w[W_P + 2 * i + ROW_X]
        G[2 * i + 1, 11] = w[W_P + 2 * i + ROW_Y]
    M[9, 9] = w[P_MN]
    M[10, 10] = w[P_MN]
    M[11, 11] = w[P_IN]


@njit(**_JIT)
def _accel_kernel(w, q, qd, effort, wrench, force_dense, qdd, lam):
    """Compiled twin of :func:`pkm_sim.integrators.kkt_accelerations` (eq. 17 with G qdd =
    -Gdot qd, the lock rows included): accelerations and multipliers (6 + n_locked) at
    (q, qd) under effort/wrench (through :func:`_set_tau`, the twin of
    :func:`pkm_sim.dynamics.generalized_force`); ``force_dense`` uses the
    dense fallback path (for tests).  Returns the status."""
    st = _set_tau(w, effort, wrench)
    if st != 0:
        return st
    w[C_DENSE_TOL] = 1e300 if force_dense else w[C_DENSE_TOL]
    for k in range(12):
        w[W_QS + k] = q[k]
        w[W_QDS + k] = qd[k]
    st = _accel(w, W_QS, W_QDS, W_X)
    if st != 0:
        return st
    for k in range(12):
        qdd[k] = w[W_X + k]
    for k in range(6):
        lam[k] = w[W_LAM + k]
    _lock_residuals(w, W_F, W_X, W_LAM, W_MU)
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            lam[6 + int(w[P_LOCKPOS + i])] = w[W_MU + i]
    return 0


def model_terms(robot: Any, q: Sequence[float], qd: Sequence[float]) -> dict[str, np.ndarray]:
    """Dense model terms computed by the kernels at q (12,) (m, rad) and qd (12,) (m/s, rad/s):
    ``M`` (12x12, eq. 15), ``b`` (12, eq. 19, N and N m), ``G`` (6x12, Jacobian of eq. 16),
    ``gdot_qd`` (6, Gdot qd, m/s^2) and ``g`` (6, eq. 16, m)."""
    w = pack_params(as_robot(robot))
    out = dict(M=np.zeros((12, 12)), b=np.zeros(12), G=np.zeros((6, 12)), gdot_qd=np.zeros(6), g=np.zeros(6))
    dense_terms(w, kernel_vector("q", q, 12), kernel_vector("qd", qd, 12), out["M"], out["b"], out["G"], out["gdot_qd"], out["g"])
    return out


def mass_matrix(robot: Any, q: Sequence[float]) -> np.ndarray:
    """M(q) (12x12; kg, kg m, kg m^2), eq. 10-15."""
    return model_terms(robot, q, np.zeros(12))["M"]


def bias_forces(robot: Any, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """b(q, qd) = Mdot qd - dT/dq (12,), eq. 19 (N, N m)."""
    return model_terms(robot, q, qd)["b"]


def constraints(robot: Any, q: Sequence[float]) -> np.ndarray:
    """g(q) (6,), eq. 16 (m)."""
    return model_terms(robot, q, np.zeros(12))["g"]


def constraint_jacobian(robot: Any, q: Sequence[float]) -> np.ndarray:
    """G = dg/dq (6x12)."""
    return model_terms(robot, q, np.zeros(12))["G"]


def constraint_bias(robot: Any, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """Gdot qd (6,), m/s^2."""
    return model_terms(robot, q, qd)["gdot_qd"]


def accelerations(
    robot: Any, q: Sequence[float], qd: Sequence[float], effort: Sequence[float],
    wrench: Sequence[float] = (0.0, 0.0, 0.0), *, dense: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Index-1 KKT forward dynamics at (q, qd) under ``effort`` (6,) (actuator order, N m, N)
    and ``wrench`` (3,) (N, N, N m): ``(qdd (12,), lam (6 + n_locked,))``, the multipliers of
    [g; L q] as in :func:`pkm_sim.integrators.kkt_accelerations`.  ``dense`` forces the
    dense 6x6 fallback solver (for tests)."""
    r = as_robot(robot)
    w = pack_params(r)
    qdd = np.zeros(12)
    lam = np.zeros(6 + int(w[P_NLOCK]))
    st = _accel_kernel(w, kernel_vector("q", q, 12), kernel_vector("qd", qd, 12), kernel_vector("effort", effort, 6),
                       kernel_vector("wrench", wrench, 3), bool(dense), qdd, lam)
    if st != 0:
        raise ConvergenceError(f"accelerations: {STATUS_TEXT.get(st, st)} at q = {np.asarray(q).tolist()}")
    return qdd, lam


# ================================================================ entry points for the stepper
def _entry_point(dispatcher: Any, *args: Any) -> Any:
    """The compiled (cached) entry point of ``dispatcher`` for the types of ``args``."""
    sig = tuple(numba.typeof(a) for a in args)
    ov = dispatcher.overloads.get(sig)
    if ov is None:
        dispatcher.compile(sig)  # loads the on-disk cache when it is there
        ov = dispatcher.overloads[sig]
    return ov.entry_point


def jit_kernels() -> tuple[Any, Any, Any]:
    """numba's entry points of :func:`step_kernel`, :func:`step_out_kernel` and
    :func:`load_kernel` for exactly the argument types :class:`FastStepper` passes (float64
    C-contiguous vectors, checked there; the pool; an int; floats and bools): calling them
    directly skips numba's per-call type dispatch, about a microsecond per period."""
    w, z12, z6, z3 = np.zeros(W_SIZE), np.zeros(12), np.zeros(6), np.zeros(3)
    return (_entry_point(step_kernel, w, z6, z3),
            _entry_point(step_out_kernel, w, z6, z3, np.zeros((1, ST_SIZE)), 0),
            _entry_point(load_kernel, w, 0.0, z12, z12, z12, np.zeros(9), z12, z12, 0.0, z12, False, z6, z3, True))


# ================================================================ batch runner
#: The ``antiwindup`` argument of :func:`pid_update` for each anti-windup strategy of
#: :data:`pkm_control.pid.ANTIWINDUP_STRATEGIES` (:func:`batch_kernel` takes "none" and "conditional_integration").
ANTIWINDUP_CODE = {"none": 0, "back_calculation": 1, "conditional_integration": 2}


@njit(**_JIT_INLINE)
def wrap_angle(a):
    """Compiled twin of :func:`pkm_sim.kinematics.wrap_angle` for one angle: a (rad) wrapped to (-pi, pi]."""
    return math.pi - ((math.pi - a) % (2.0 * math.pi))


@njit(**_JIT_INLINE)
def pid_update(p, i, d, e, r, u_min, u_max, antiwindup, dt, i_term, i_min=-math.inf, i_max=math.inf, tt_inv=0.0,
               deadband=0.0):
    """Compiled twin of :meth:`pkm_control.pid.VectorPid.compute` for one channel, given the derivative
    signal ``r`` (the error rate, filtered by the caller where the channel has a filter):
    ``u = clip(p e + i_term + d r, u_min, u_max)``, then the integral update (``antiwindup`` 0 none:
    ``i_term += dt i e``; 1 back-calculation: ``+= dt (i e + (u - u_unsat) tt_inv)`` where i != 0; 2
    conditional integration: ``+= dt i e`` unless saturated and ``e u_unsat > 0``), none where
    |e| < ``deadband``, then clamped to [i_min, i_max].  Returns ``(u, i_term, saturated)`` (command
    units, as the gains)."""
    u_unsat = p * e + i_term + d * r
    u = min(max(u_unsat, u_min), u_max)
    sat = u != u_unsat
    if antiwindup == 1:
        inc = dt * (i * e + ((u - u_unsat) * tt_inv if i != 0.0 else 0.0))
    elif antiwindup == 2 and sat and e * u_unsat > 0.0:
        inc = 0.0
    else:
        inc = dt * i * e
    if abs(e) < deadband:
        inc = 0.0
    return u, min(max(i_term + inc, i_min), i_max), sat


@njit(**_JIT_INLINE)
def solve3(a00, a01, a02, a10, a11, a12, a20, a21, a22, b0, b1, b2):
    """x of the 3x3 system A x = b (A by rows) by Cramer's rule, and det A; x is NaN where det A = 0."""
    det = det3(a00, a01, a02, a10, a11, a12, a20, a21, a22)
    if det == 0.0:
        return math.nan, math.nan, math.nan, det
    x0 = det3(b0, a01, a02, b1, a11, a12, b2, a21, a22) / det
    x1 = det3(a00, b0, a02, a10, b1, a12, a20, b2, a22) / det
    x2 = det3(a00, a01, b0, a10, a11, b1, a20, a21, b2) / det
    return x0, x1, x2, det


@njit(**_JIT)
def inverse_dynamics_kernel(w, q, qd, qdd, effort):
    """Compiled twin of :func:`pkm_sim.dynamics.inverse_dynamics_full` without a wrench (eq. 20): the
    actuator efforts (6,) (actuator order, N m and N; a locked chain's zeta entry is its slider's
    reaction) into ``effort`` for the state q, qd, qdd (12,) (m, rad and rates).  With r = M qdd + b,
    the passive rows give the multipliers: chain i's beta row fixes lam_i's component across its leg,
    -r_beta_i / l3, and the platform rows the leg forces f_i along e(beta_i), a 3x3 system whose matrix
    has the leg directions e(beta_i) and moments h cos(beta_i - alpha - gamma_i) as columns (singular
    exactly where det A = 0); then tau = r + G^T lam.  Returns 0, or 1 where that system is singular
    (a type-II singularity: no finite inverse dynamics; the efforts are then NaN)."""
    for k in range(12):
        w[W_QS + k] = q[k]
        w[W_QDS + k] = qd[k]
    _terms(w, W_QS, W_QDS, True)
    l2 = w[P_L2]
    l3 = w[P_L3]
    r = np.empty(12)
    for i in range(3):
        o = W_M + BLK_SIZE * i
        for a in range(3):
            v = w[W_B + 3 * i + a]
            for b in range(3):
                v += w[o + 3 * a + b] * qdd[3 * i + b]
            r[3 * i + a] = v
    r[9] = w[P_MN] * qdd[9] + w[W_B + 9]
    r[10] = w[P_MN] * qdd[10] + w[W_B + 10]
    r[11] = w[P_IN] * qdd[11] + w[W_B + 11]
    # lam_i = c_i n_i + f_i u_i, u_i = e(beta_i), n_i = (-sin beta_i, cos beta_i): the beta row gives c_i
    rx = r[9]
    ry = r[10]
    s = -r[11]
    ux = np.empty(3)
    uy = np.empty(3)
    qu = np.empty(3)
    c = np.empty(3)
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        px = w[W_P + 2 * i + ROW_X]
        py = w[W_P + 2 * i + ROW_Y]
        c[i] = -r[3 * i + Q_BETA] / l3
        ux[i] = cb
        uy[i] = sb
        qu[i] = px * cb + py * sb
        rx -= c[i] * (-sb)
        ry -= c[i] * cb
        s -= c[i] * (px * (-sb) + py * cb)
    f0, f1, f2, det = solve3(ux[0], ux[1], ux[2], uy[0], uy[1], uy[2], qu[0], qu[1], qu[2], rx, ry, s)
    scale = (math.sqrt(ux[0] ** 2 + uy[0] ** 2 + qu[0] ** 2) * math.sqrt(ux[1] ** 2 + uy[1] ** 2 + qu[1] ** 2)
             * math.sqrt(ux[2] ** 2 + uy[2] ** 2 + qu[2] ** 2))
    if not abs(det) > 8.0 * 2.220446049250313e-16 * scale:
        for k in range(6):
            effort[k] = math.nan
        return 1
    fs = (f0, f1, f2)
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        lx = c[i] * (-sb) + fs[i] * cb
        ly = c[i] * cb + fs[i] * sb
        effort[3 + i] = r[3 * i + Q_ZETA] + w[P_CG + i] * lx + w[P_SG + i] * ly
        effort[i] = r[3 * i + Q_THETA] + l2 * (-w[o + TRIG_SIN_THETA] * lx + w[o + TRIG_COS_THETA] * ly)
    return 0


@njit(**_JIT)
def batch_kernel(ws, sp_pos, sp_vel, sp_idx, gains, ff, ff_idx, wrench, desired, lim, aw, dt, record_every,
                  poses, err_xy, err_alpha, status, steps_done, n_first, n_stop):
    """Closed-loop simulations n_first .. n_stop - 1 (rows of ws), without the GIL so that
    threads run them in parallel: per control
    period the PID of :class:`pkm_control.Controller` (:func:`pid_update` on the wrapped
    rotary error and the velocity error, anti-windup ``aw`` 0 none / 2 conditional
    integration, total clamped to ``lim``) plus the feed-forward row, then one :func:`step_kernel`.  Pose errors (max
    over time of |(x, y) - desired| in m and |alpha - desired| in rad) at t_1 .. t_K."""
    n_k = sp_pos.shape[1]
    for n in range(n_first, n_stop):
        w = ws[n]
        s = sp_idx[n]
        fi = ff_idx[n]
        i_term = np.zeros(6)
        effort = np.zeros(6)
        wr = np.zeros(3)
        exy = 0.0
        eal = 0.0
        st = 0
        k_done = 0
        for k in range(n_k):
            # errors at t_k (actuator order: theta_i at q[3i+1], zeta_i at q[3i])
            for j in range(6):
                iq = 3 * j + 1 if j < 3 else 3 * (j - 3)
                locked = j >= 3 and w[P_LOCK + j - 3] != 0.0
                e = sp_pos[s, k, j] - w[S0 + ST_Q + iq]
                if j < 3 and (e > math.pi or e <= -math.pi):
                    e = wrap_angle(e)
                ed = sp_vel[s, k, j] - w[S0 + ST_QD + iq]
                if locked:
                    e = 0.0
                    ed = 0.0
                f = ff[fi, k, j] if ff.shape[0] > 0 else 0.0
                u, i_term[j], _ = pid_update(gains[n, j, 0], gains[n, j, 1], gains[n, j, 2], e, ed, -lim[j] - f,
                                             lim[j] - f, aw, dt, i_term[j])
                total = min(max(u + f, -lim[j]), lim[j])
                effort[j] = 0.0 if locked else total
            for j in range(3):
                wr[j] = wrench[k, j] if wrench.shape[0] > 0 else 0.0
            st = step_kernel(w, effort, wr)
            if st != 0:
                break
            k_done = k + 1
            if desired.shape[0] > 0:  # platform pose error at t_{k+1}
                dx = w[S0 + ST_Q + Q_X] - desired[s, k + 1, 0]
                dy = w[S0 + ST_Q + Q_Y] - desired[s, k + 1, 1]
                exy = max(exy, math.sqrt(dx * dx + dy * dy))
                eal = max(eal, abs(w[S0 + ST_Q + Q_ALPHA] - desired[s, k + 1, 2]))
            if record_every > 0 and (k + 1) % record_every == 0:
                m = (k + 1) // record_every
                for j in range(3):
                    poses[n, m, j] = w[S0 + ST_Q + 9 + j]
        status[n] = st
        steps_done[n] = k_done
        err_xy[n] = exy
        err_alpha[n] = eal


# ================================================================ a cache compiled from other sources
def backend_fingerprint() -> str:
    """crc32 (hex) of the compiled backend's sources (every ``pkm_sim/fast*.py``) and of the
    workspace offsets (:data:`pkm_sim.fast_layout.LAYOUT_FINGERPRINT`)."""
    h = zlib.crc32(str(LAYOUT_FINGERPRINT).encode())
    for path in sorted(Path(__file__).parent.glob("fast*.py")):
        h = zlib.crc32(path.read_bytes(), h)
    return f"{h:08x}"


def package_cache_dir() -> Path:
    """The folder of numba's cache files of this package's kernels (numba's own naming)."""
    from numba.core.caching import _CacheLocator

    return cache_dir() / _CacheLocator.get_suitable_cache_subpath(__file__)


def _drop_stale_cache() -> None:
    """Remove the package's cached kernels if they were compiled from other sources.

    numba checks a cached kernel against the time stamp of its own file only, but a kernel inlines
    kernels of the other ``fast_*`` modules and the offsets of :mod:`pkm_sim.fast_layout`: after an
    edit of one of those it would load code built from the old ones.  The fingerprint the cache was
    written with is kept beside it; when it differs, the cache files go before any kernel loads.
    """
    folder = package_cache_dir()
    stamp = folder / "backend.fingerprint"
    now = backend_fingerprint()
    try:
        if stamp.read_text() == now:
            return
    except OSError:
        pass
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for f in folder.glob("*.nb[ic]"):
            f.unlink(missing_ok=True)
        stamp.write_text(now)
    except OSError:  # a read-only cache: numba then compiles in memory
        return
    for obj in list(globals().values()):
        if isinstance(obj, numba.core.dispatcher.Dispatcher):
            obj.recompile()  # drops entries already loaded in this process


_drop_stale_cache()
