"""The model terms in the workspace: compiled twins of :mod:`pkm_sim.dynamics` (eq. 10-19).

``M`` (eq. 15) is block diagonal: three 3x3 chain blocks ``M_i`` (eq. 12) and the constant
platform diagonal ``M_N = diag(m_n, m_n, I_n)``; the two constraint rows of chain ``i``
(eq. 16) touch only its own coordinates (``G_i``, 2x3) and the platform pose
(``P_i = [-I_2 | p_i]``, ``p_i = dg_i/dalpha``).  The kernels here write those blocks, g, -Gdot qd,
b and a cache of the chains' sines and cosines into the workspace (:mod:`pkm_sim.compiled.layout`);
:func:`dense_terms` writes the dense matrices for callers outside the kernels.
"""
from __future__ import annotations

import math

from .layout import (
    BLK_BB, BLK_BT, BLK_BZ, BLK_SIZE, BLK_TB, BLK_TT, BLK_TZ, BLK_ZB, BLK_ZT, BLK_ZZ, GC_SIZE, G_XB, G_XT, G_XZ,
    G_YB, G_YT, G_YZ, HN_A, HN_X, HN_Y, P_AX, P_AY, P_CG, P_CTB, P_CZB, P_CZT, P_H, P_IN, P_L2, P_L3, P_LOCK, P_MBB,
    P_MN, P_MTT, P_MZZ, P_SG, Q_ALPHA, Q_BETA, Q_THETA, Q_X, Q_Y, Q_ZETA, ROW_X, ROW_Y, TRIG_COS_ALPHA_GAMMA,
    TRIG_COS_BETA, TRIG_COS_THETA, TRIG_SIN_ALPHA_GAMMA, TRIG_SIN_BETA, TRIG_SIN_THETA, TRIG_SIZE, W_B, W_C,
    W_COS_ALPHA, W_G, W_GC, W_HN, W_M, W_P, W_QDS, W_QS, W_SIN_ALPHA, W_TRIG,
)
from .jit import JIT, JIT_INLINE, njit
from .numerics import det3

__all__ = ["chain_terms", "platform_terms", "structured_terms", "velocity_terms", "constraint_times", "constraints_at",
           "normalized_det", "type1_of_chain", "dense_terms"]


# ================================================================ model terms
@njit(**JIT_INLINE)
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


@njit(**JIT_INLINE)
def chain_rate_terms(w, i, ct, st, cb, sb, cag, sag, thd, bd, ad2, want_b):
    """Chain i's -Gdot_i qd into W_C and, if ``want_b``, b_i (eq. 19) into W_B, given the cos/sin of
    theta_i, beta_i, alpha + gamma_i, the rates thetadot_i, betadot_i and alphadot^2."""
    h = w[P_H]
    l2 = w[P_L2]
    l3 = w[P_L3]
    thd2 = thd * thd
    bd2 = bd * bd
    w[W_C + 2 * i + ROW_X] = l2 * thd2 * ct + l3 * bd2 * cb + h * ad2 * sag
    w[W_C + 2 * i + ROW_Y] = l2 * thd2 * st + l3 * bd2 * sb - h * ad2 * cag
    if want_b:
        cg = w[P_CG + i]
        sg = w[P_SG + i]
        stb = st * cb - ct * sb  # sin(theta - beta)
        w[W_B + 3 * i + Q_ZETA] = -w[P_CZT] * (cg * ct + sg * st) * thd2 - w[P_CZB] * (cg * cb + sg * sb) * bd2
        w[W_B + 3 * i + Q_THETA] = w[P_CTB] * stb * bd2
        w[W_B + 3 * i + Q_BETA] = -w[P_CTB] * stb * thd2


@njit(**JIT_INLINE)
def chain_terms(w, i, ca, sa, ad2, oq, oqd, want_b):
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
    chain_rate_terms(w, i, ct, st, cb, sb, cag, sag, thd, bd, ad2, want_b)


@njit(**JIT_INLINE)
def platform_terms(w, ca, sa, want_b):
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


@njit(**JIT)
def structured_terms(w, oq, oqd, want_b):
    """Structured terms at (q, qd) = (w[oq:oq+12], w[oqd:oqd+12]): M blocks (eq. 12),
    G_i and p_i (Jacobian of eq. 16), g (eq. 16), -Gdot qd, b (eq. 19) if ``want_b``,
    and the trig cache.  H := M (its inverse blocks in W_HI, platform in W_HN)."""
    al = w[oq + Q_ALPHA]
    ad = w[oqd + Q_ALPHA]
    ca = math.cos(al)
    sa = math.sin(al)
    for i in range(3):
        chain_terms(w, i, ca, sa, ad * ad, oq, oqd, want_b)
    platform_terms(w, ca, sa, want_b)

@njit(**JIT_INLINE)
def velocity_terms(w, oqd, want_b):
    """-Gdot qd and b for a new qd at the configuration of the last :func:`structured_terms` (trig cache)."""
    ad = w[oqd + Q_ALPHA]
    ad2 = ad * ad
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        chain_rate_terms(w, i, w[o + TRIG_COS_THETA], w[o + TRIG_SIN_THETA], w[o + TRIG_COS_BETA], w[o + TRIG_SIN_BETA],
                         w[o + TRIG_COS_ALPHA_GAMMA], w[o + TRIG_SIN_ALPHA_GAMMA], w[oqd + 3 * i + Q_THETA],
                         w[oqd + 3 * i + Q_BETA], ad2, want_b)


@njit(**JIT_INLINE)
def constraint_times(w, ov, oo):
    """w[oo:oo+6] = G v, v (12,) at w[ov:]."""
    for i in range(3):
        og = W_GC + GC_SIZE * i
        p0 = w[W_P + 2 * i + ROW_X]
        p1 = w[W_P + 2 * i + ROW_Y]
        w[oo + 2 * i + ROW_X] = (w[og + G_XZ] * w[ov + 3 * i + Q_ZETA] + w[og + G_XT] * w[ov + 3 * i + Q_THETA]
                                 + w[og + G_XB] * w[ov + 3 * i + Q_BETA] - w[ov + Q_X] + p0 * w[ov + Q_ALPHA])
        w[oo + 2 * i + ROW_Y] = (w[og + G_YZ] * w[ov + 3 * i + Q_ZETA] + w[og + G_YT] * w[ov + 3 * i + Q_THETA]
                               + w[og + G_YB] * w[ov + 3 * i + Q_BETA] - w[ov + Q_Y] + p1 * w[ov + Q_ALPHA])


@njit(**JIT_INLINE)
def normalized_det(c0, s0, k0, c1, s1, k1, c2, s2, k2):
    """det(A) / (l3^3 h) (eq. 7) of c_i, s_i, k_i = cos b_i, sin b_i, cos(b_i - alpha - gamma_i); twin of K.det_A_normalized."""
    return det3(c0, s0, -k0, c1, s1, -k1, c2, s2, -k2)


@njit(**JIT_INLINE)
def type1_of_chain(w, i, sbt, cbg):
    """Chain i's type-I indicator (twin of :func:`pkm_sim.kinematics.type1_indicator`): |sbt| for a locked
    chain, hypot(sbt, cbg) with an active slider; ``sbt`` = sin(beta_i - theta_i), ``cbg`` =
    cos(beta_i - gamma_i)."""
    if w[P_LOCK + i] != 0.0:
        return abs(sbt)
    return math.sqrt(sbt * sbt + cbg * cbg)


@njit(**JIT)
def constraints_at(w, oq):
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


# ================================================================ dense wrappers
@njit(**JIT)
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
    structured_terms(w, W_QS, W_QDS, True)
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
