"""The KKT system ``[[H, G^T], [G, 0]] [x; lam] = [f; c]`` of the kernels, factored and solved.

``H = M`` for the accelerations and projections, ``H`` = the Newton matrix of a BDF step.  The
chains are eliminated onto the platform, a 3x3 system:

    W_i = H_i^-1 G_i^T,  E_i = (G_i W_i)^-1,  r_i = G_i H_i^-1 f_i - c_i,
    (H_N + sum_i P_i^T E_i P_i) x_N = f_N - sum_i P_i^T E_i r_i,
    lam_i = E_i (r_i + P_i x_N),  x_i = H_i^-1 f_i - W_i lam_i,

with a fallback to the dense 6x6 Schur complement ``G H^-1 G^T`` (LU) when a chain's
``G_i W_i`` is ill-conditioned (a locked chain at its type-I singularity).  A locked
chain (RRR, ``zeta_i = 0``) is one mechanism: its block is inverted on (theta_i, beta_i)
and padded with zeros, which is the exact elimination of the extra constraint row
``zeta_i = 0`` of :func:`pkm_sim.dynamics.lock_matrix`; the lock multiplier is the
residual of that zeta row.  Status codes: 0 ok, 2 singular (:data:`~pkm_sim.compiled.layout.STATUS_TEXT`).
"""
from __future__ import annotations

import math

from .layout import (
    BLK_BB, BLK_BT, BLK_BZ, BLK_SIZE, BLK_TB, BLK_TT, BLK_TZ, BLK_ZB, BLK_ZT, BLK_ZZ, C_DENSE_TOL, E_SIZE, E_XX,
    E_XY, E_YX, E_YY, GC_SIZE, G_XB, G_XT, G_XZ, G_YB, G_YT, G_YZ, HN_A, HN_X, HN_Y, N_AA, N_AX, N_AY, N_XA, N_XX,
    N_XY, N_YA, N_YX, N_YY, PT_AA, PT_OK, PT_SIZE, PT_XA, PT_YA, P_IN, P_LOCK, P_MN, Q_ALPHA, Q_BETA, Q_THETA, Q_X,
    Q_Y, Q_ZETA, ROW_X, ROW_Y, S0, ST_EFF, ST_WR, WC_BX, WC_BY, WC_SIZE, WC_TX, WC_TY, WC_ZX, WC_ZY, W_B, W_C,
    W_DENSE, W_E, W_F, W_GC, W_HI, W_HN, W_LAM, W_M, W_NI, W_P, W_PIV, W_S, W_SCR, W_TAU, W_WC,
)
from .jit import JIT, JIT_INLINE, njit
from .numerics import inverse3
from .terms import chain_terms, platform_terms

__all__ = ["invert_blocks", "factor_kkt", "solve_kkt", "factor_mass_kkt", "lock_residuals", "kkt_accelerations",
           "set_forces"]


@njit(**JIT)
def invert_blocks(w, src):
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
            det, i00, i01, i02, i10, i11, i12, i20, i21, i22 = inverse3(
                w[o + BLK_ZZ], w[o + BLK_ZT], w[o + BLK_ZB], w[o + BLK_TZ], w[o + BLK_TT], w[o + BLK_TB],
                w[o + BLK_BZ], w[o + BLK_BT], w[o + BLK_BB])
            if det == 0.0 or not math.isfinite(det):
                return 2
            w[d + BLK_ZZ] = i00
            w[d + BLK_ZT] = i01
            w[d + BLK_ZB] = i02
            w[d + BLK_TZ] = i10
            w[d + BLK_TT] = i11
            w[d + BLK_TB] = i12
            w[d + BLK_BZ] = i20
            w[d + BLK_BT] = i21
            w[d + BLK_BB] = i22
    return 0


@njit(**JIT_INLINE)
def _store_platform_inverse(w, k00, k01, k02, k10, k11, k12, k20, k21, k22):
    """W_NI := (H_N + sum_i P_i^T E_i P_i)^-1, given by rows."""
    o = W_NI
    w[o + N_XX] = k00
    w[o + N_XY] = k01
    w[o + N_XA] = k02
    w[o + N_YX] = k10
    w[o + N_YY] = k11
    w[o + N_YA] = k12
    w[o + N_AX] = k20
    w[o + N_AY] = k21
    w[o + N_AA] = k22


@njit(**JIT)
def factor_kkt(w):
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
    det, k00, k01, k02, k10, k11, k12, k20, k21, k22 = inverse3(n00, n01, n02, n10, n11, n12, n20, n21, n22)
    if det == 0.0 or not math.isfinite(det):
        return 2
    _store_platform_inverse(w, k00, k01, k02, k10, k11, k12, k20, k21, k22)
    return 0


@njit(**JIT)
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


@njit(**JIT_INLINE)
def solve_kkt(w, of, oc, ox, ol):
    """Solve [[H, G^T], [G, 0]] [x; lam] = [f; c] with the factors of :func:`factor_kkt`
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


@njit(**JIT)
def _solve_dense(w, of, oc, ox, ol):
    """Dense fallback of :func:`solve_kkt`: S lam = G H^-1 f - c, x = H^-1 (f - G^T lam)."""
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


@njit(**JIT_INLINE)
def _factor_chain(w, i, ca, sa, ad2, oq, oqd, want_b):
    """Chain i of :func:`factor_mass_kkt`: its terms (:func:`chain_terms`), M_i^-1, W_i, E_i and
    its platform terms of P_i^T E_i P_i (in W_SCR); returns False if G_i W_i is
    ill-conditioned (the dense fallback's case)."""
    chain_terms(w, i, ca, sa, ad2, oq, oqd, want_b)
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
        det, i00, i01, i02, _, i11, i12, _, _, i22 = inverse3(m11, m12, m13, m12, m22, m23, m13, m23, m33)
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


@njit(**JIT)
def factor_mass_kkt(w, oq, oqd, want_b):
    """structured_terms + invert_blocks(M) + factor_kkt in one pass (H = M, symmetric): the terms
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
    platform_terms(w, ca, sa, want_b)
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
    det, k00, k01, k02, _, k11, k12, _, _, k22 = inverse3(n00, n01, n02, n01, n11, n12, n02, n12, n22)
    if not det > 0.0:
        return 2
    _store_platform_inverse(w, k00, k01, k02, k01, k11, k12, k02, k12, k22)
    return 0


@njit(**JIT)
def lock_residuals(w, src, ox, ol, oo):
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


@njit(**JIT)
def kkt_accelerations(w, oq, oqd, oo):
    """Index-1 KKT accelerations (eq. 17 with G qdd = -Gdot qd) at (q, qd) into w[oo:oo+12]
    and the multipliers into w[W_LAM:]; tau + Q_ext must be in w[W_TAU:].  Status code."""
    if factor_mass_kkt(w, oq, oqd, True) != 0:
        return 2
    for k in range(12):
        w[W_F + k] = w[W_TAU + k] - w[W_B + k]
    solve_kkt(w, W_F, W_C, oo, W_LAM)
    return 0


@njit(**JIT)
def set_forces(w, effort, wrench):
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
