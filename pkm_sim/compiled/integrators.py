"""The compiled integrator steps (twins of :mod:`pkm_sim.integrators`): the projection onto
``g = 0`` and ``G qd = 0``, one classical RK4 step of the index-1 KKT form (eq. 17), and one
BDF1/BDF2 step of the index-3 DAE (eq. 21) with Newton, its analytic Jacobian and a line search."""
from __future__ import annotations

import math

from .layout import (
    BLK_BB, BLK_BT, BLK_SIZE, BLK_TB, BLK_TT, BLK_ZB, BLK_ZT, C_FTOL, C_MAXIT, C_MREF, C_PMAXIT, C_PTOL, C_XTOL,
    FR_G, GC_SIZE, HN_A, HN_X, HN_Y, K_A1, K_A2, K_A3, K_A4, K_V2, K_V3, P_CG, P_CTB, P_CZB, P_CZT, P_H, P_IN, P_L2,
    P_L3, P_LOCK, P_LOCKPOS, P_MN, P_SG, Q_ALPHA, Q_BETA, Q_THETA, Q_X, Q_Y, Q_ZETA, ROW_X, ROW_Y, S0, ST_FLAST,
    ST_LAM, ST_MEMQ, ST_MEMQD, ST_NMEM, ST_Q, ST_QD, ST_QDD, ST_RESG, TRIG_COS_ALPHA_GAMMA, TRIG_COS_BETA,
    TRIG_COS_THETA, TRIG_SIN_ALPHA_GAMMA, TRIG_SIN_BETA, TRIG_SIN_THETA, TRIG_SIZE, W_B, W_C, W_CV, W_D, W_F, W_FR,
    W_G, W_GC, W_HN, W_JB, W_K, W_LAM, W_M, W_MU, W_P, W_PSQ, W_PSU, W_QDS, W_QS, W_TAU, W_TL, W_TQ, W_TRIG, W_U,
    W_VALID, W_X, W_ZL, W_ZQ,
)
from .jit import JIT, njit
from .solve import factor_kkt, factor_mass_kkt, invert_blocks, kkt_accelerations, lock_residuals, solve_kkt
from .terms import constraint_times, constraints_at, structured_terms, velocity_terms

__all__ = ["project", "rk4_substep", "state_kkt", "bdf_substep", "shift_history"]


# ================================================================ projection
@njit(**JIT)
def _max_abs_g(w):
    """max |g| over W_G (m); NaN if any entry is NaN."""
    res = 0.0
    for k in range(6):
        a = abs(w[W_G + k])
        if a > res or not a == a:
            res = a
    return res


@njit(**JIT)
def _position_newton_step(w, oq):
    """q += dq with [[M, G^T], [G, 0]] [dq; nu] = [0; -g] (the factors and g in w): the
    minimum-norm step in the metric of M."""
    for k in range(12):
        w[W_F + k] = 0.0
    for k in range(6):
        w[W_CV + k] = -w[W_G + k]
    solve_kkt(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[oq + k] += w[W_X + k]


@njit(**JIT)
def project(w):
    """Project the state q onto g(q) = 0 (Newton, minimum-norm steps in the metric of M) and
    qd onto G qd = 0 (M-orthogonal).  Leaves the terms and factors of the final q in w.
    Returns the status."""
    oq = S0 + ST_Q
    oqd = S0 + ST_QD
    it = 0
    maxit = int(w[C_PMAXIT])
    while True:
        st = factor_mass_kkt(w, oq, oqd, False)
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
    constraint_times(w, oqd, W_CV)
    for k in range(6):
        w[W_CV + k] = -w[W_CV + k]
    for k in range(12):
        w[W_F + k] = 0.0
    solve_kkt(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[oqd + k] += w[W_X + k]
    return 0


@njit(**JIT)
def _presolve_projection(w):
    """First Newton step of the position projection with the factors already in w (those of
    the last RK4 stage, O(h^2) away): a simplified Newton step that saves one factorization
    per step.  :func:`project` then iterates with exact factors to the tolerance, so the
    end point is the reference's to round-off."""
    oq = S0 + ST_Q
    constraints_at(w, oq)
    if _max_abs_g(w) > w[C_PTOL]:  # else already projected (or not finite: project reports it)
        _position_newton_step(w, oq)


# ================================================================ kkt_rk4
@njit(**JIT)
def rk4_substep(w, h):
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
        solve_kkt(w, W_F, W_C, a1, W_LAM)
    elif kkt_accelerations(w, oq, oqd, a1) != 0:
        return 2
    w[W_VALID] = 0.0
    for k in range(12):
        w[W_QS + k] = w[oq + k] + hh * w[oqd + k]
        w[v2 + k] = w[oqd + k] + hh * w[a1 + k]
    if kkt_accelerations(w, W_QS, v2, a2) != 0:
        return 2
    for k in range(12):
        w[W_QS + k] = w[oq + k] + hh * w[v2 + k]
        w[v3 + k] = w[oqd + k] + hh * w[a2 + k]
    if kkt_accelerations(w, W_QS, v3, a3) != 0:
        return 2
    for k in range(12):
        w[W_QS + k] = w[oq + k] + h * w[v3 + k]
        w[W_QDS + k] = w[oqd + k] + h * w[a3 + k]
    if kkt_accelerations(w, W_QS, W_QDS, a4) != 0:
        return 2
    h6 = h / 6.0
    for k in range(12):
        w[oq + k] += h6 * (w[oqd + k] + 2.0 * w[v2 + k] + 2.0 * w[v3 + k] + w[W_QDS + k])
        w[oqd + k] += h6 * (w[a1 + k] + 2.0 * w[a2 + k] + 2.0 * w[a3 + k] + w[a4 + k])
    _presolve_projection(w)
    st = project(w)
    if st == 0:  # b and -Gdot qd at the projected state: the factors of its q are in w already
        velocity_terms(w, oqd, True)
        w[W_VALID] = 1.0
    return st


@njit(**JIT)
def state_kkt(w):
    """qdd and lam (loop + lock multipliers) of the state from the KKT system, reusing the
    terms and factors already in w (those of the state, W_VALID)."""
    for k in range(12):
        w[W_F + k] = w[W_TAU + k] - w[W_B + k]
    solve_kkt(w, W_F, W_C, S0 + ST_QDD, S0 + ST_LAM)
    lock_residuals(w, W_F, S0 + ST_QDD, S0 + ST_LAM, W_MU)
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            w[S0 + ST_LAM + 6 + int(w[P_LOCKPOS + i])] = w[W_MU + i]


# ================================================================ BDF (index 3)
@njit(**JIT)
def _bdf_residual(w, oz, ol, hb):
    """Step equations of the paper's BDF at z = (q at w[oz:], Lam at w[ol:]) into W_FR:
    F1 = M(q) (q - psi_q - hb psi_u) + hb^2 (b(q, u) - f) + G^T Lam, F2 = g(q), with
    u = (q - psi_q) / hb.  Locked chains: the zeta row is eliminated, its value is the
    lock multiplier (W_MU, scaled by hb^2).  Returns (max |scaled F|, |scaled F|^2);
    F1 rows are scaled by 1/diag(M) (constant)."""
    for k in range(12):
        w[W_U + k] = (w[oz + k] - w[W_PSQ + k]) / hb
        w[W_D + k] = w[oz + k] - w[W_PSQ + k] - hb * w[W_PSU + k]
    structured_terms(w, oz, W_U, True)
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


@njit(**JIT)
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
    if invert_blocks(w, W_JB) != 0:
        return 2
    w[W_HN + HN_X] = w[P_MN]
    w[W_HN + HN_Y] = w[P_MN]
    w[W_HN + HN_A] = w[P_IN] + daa
    return factor_kkt(w)


@njit(**JIT)
def bdf_substep(w, h, order_max):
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
        solve_kkt(w, W_FR, W_FR + FR_G, W_X, W_LAM)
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


@njit(**JIT)
def shift_history(w, h):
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
    if factor_mass_kkt(w, S0 + ST_Q, S0 + ST_QD, False) != 0:
        return 2
    for k in range(6):
        w[W_CV + k] = 0.0
    solve_kkt(w, W_F, W_CV, W_X, W_LAM)
    for k in range(12):
        w[S0 + ST_MEMQ + k] += 0.5 * h * h * w[W_X + k]
        w[S0 + ST_MEMQD + k] -= h * w[W_X + k]
    return 0
