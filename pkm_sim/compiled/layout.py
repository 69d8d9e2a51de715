"""Workspace layout and parameters of the compiled kernels (no numba needed to read it).

One float64 array per simulation (the *workspace* ``w``) holds the robot parameters, the
stepper configuration, the state block and every scratch value of the kernels.
This module holds the offsets into it, :func:`pack_params` (a workspace for a robot) and the
input checks shared by the Python wrappers; the kernels and the stepper import it.
"""
from __future__ import annotations

import math
import zlib
from typing import Any

import numpy as np

from ..dynamics import as_vector, model_constants

#: Integrators with a compiled step (the names of :data:`pkm_sim.INTEGRATORS`).
COMPILED_INTEGRATORS: tuple[str, ...] = ("kkt_rk4", "bdf2", "bdf1")

# ============================================================== workspace layout
# One float64 array per simulation holds the parameters, the configuration, the state
# and every scratch value.  Offsets are module constants (compile-time in numba).
# -- robot parameters
P_H, P_A, P_L2, P_L3 = 0, 1, 2, 3
P_M1, P_M2, P_M3, P_MN, P_IN = 4, 5, 6, 7, 8
P_MZZ, P_MTT, P_MBB, P_CZT, P_CZB, P_CTB = 9, 10, 11, 12, 13, 14  # eq. 12 coefficients
P_CG = 15  # (3,) cos gamma_i
P_SG = 18  # (3,) sin gamma_i
P_AX = 21  # (3,) a e(gamma_i + pi/2): middle of linear actuator i, x
P_AY = 24  # (3,) y
P_LOCK = 27  # (3,) 1.0 if chain i is locked (zeta_i = 0)
P_LOCKPOS = 30  # (3,) position of chain i's multiplier among the lock rows (or -1)
P_NLOCK = 33
# -- configuration of the stepper
C_DT = 34  # s, control period
C_SUB = 35  # internal steps per period
C_METHOD = 36  # 0 kkt_rk4, 1 bdf1, 2 bdf2
C_PTOL = 37  # m, position projection tolerance (kkt_rk4)
C_PMAXIT = 38  # max projection Newton steps
C_FTOL = 39  # BDF: tolerance on the scaled residual
C_XTOL = 40  # BDF: tolerance on the scaled Newton increment
C_MAXIT = 41  # BDF: max Newton iterations per step
C_MREF = 42  # kg, scale of Lam in the BDF increment test (max diag M)
C_DENSE_TOL = 43  # relative conditioning threshold of G_i W_i for the dense fallback
C_HSHIFT = 44  # BDF2: shift the history at a jump of the held force (1.0) or not
# -- state (what a SimState holds); copied out after each step
S0 = 48
ST_T, ST_Q, ST_QD, ST_QDD, ST_LAM = 0, 1, 13, 25, 37  # lam: 6 loop + n_locked lock multipliers (N)
ST_EFF, ST_WR = 46, 52  # applied effort (6, locked zeta entries 0), wrench (3)
ST_DETA, ST_RESG, ST_RESV, ST_ITERS, ST_STATUS = 55, 56, 57, 58, 59
ST_NMEM, ST_MEMQ, ST_MEMQD = 60, 61, 73  # BDF2 history (q, qd) of the previous step
ST_TYPE1 = 85  # min_i |sin(beta_i - theta_i)|
ST_FLAST = 86  # (12) generalised force (tau + Q_ext, q order) of the last step
ST_SIZE = 98
# -- structured model terms at one configuration
W_M = S0 + ST_SIZE  # (27) chain blocks of M, row major
W_HI = W_M + 27  # (27) chain blocks of H^-1 (zero-padded for locked chains)
W_HN = W_HI + 27  # (3) diagonal of the platform block of H
W_GC = W_HN + 3  # (18) G_i: [x-row 3 | y-row 3] per chain
W_P = W_GC + 18  # (6) p_i = dg_i/dalpha
W_G = W_P + 6  # (6) g(q), eq. 16
W_C = W_G + 6  # (6) -Gdot qd
W_B = W_C + 6  # (12) b(q, qd), eq. 19
W_TRIG = W_B + 12  # (20) cos/sin theta_i, beta_i, alpha + gamma_i per chain; cos/sin alpha
W_WC = W_TRIG + 20  # (18) W_i = H_i^-1 G_i^T, 3x2 row major
W_E = W_WC + 18  # (12) E_i = (G_i W_i)^-1, 2x2
W_NI = W_E + 12  # (9) (H_N + sum P_i^T E_i P_i)^-1
W_DENSE = W_NI + 9  # (1) 1.0 if the dense fallback is in use
W_S = W_DENSE + 1  # (36) dense Schur complement / LU factors
W_PIV = W_S + 36  # (6) LU pivots
W_SCR = W_PIV + 6  # (12) scratch of the solver
# -- integrator scratch
W_TAU = W_SCR + 12  # (12) tau + Q_ext in q order
W_F = W_TAU + 12  # (12) right-hand side of the solver
W_CV = W_F + 12  # (6) constraint right-hand side
W_X = W_CV + 6  # (12) solution
W_LAM = W_X + 12  # (6) multipliers of the solution
W_K = W_LAM + 6  # (72) RK4 stages: a1, a2, a3, a4, v2, v3
W_QS = W_K + 72  # (12) stage q
W_QDS = W_QS + 12  # (12) stage qd
W_BK = W_QDS + 12  # (ST_SIZE) backup of the whole state block, restored on failure
W_PSQ = W_BK + ST_SIZE  # BDF: psi_q, psi_u, u, d, trial q, trial Lam, Lam, dz (q 12 + Lam 6)
W_PSU = W_PSQ + 12
W_U = W_PSU + 12
W_D = W_U + 12
W_ZQ = W_D + 12
W_ZL = W_ZQ + 12
W_TQ = W_ZL + 6
W_TL = W_TQ + 12
W_FR = W_TL + 6  # (18) residual F1 (12), F2 (6)
W_MU = W_FR + 18  # (3) lock multipliers (scaled) per chain
W_JB = W_MU + 3  # (27) chain blocks of the BDF Newton matrix
W_VALID = W_JB + 27  # (1) 1.0 if the terms, b, -Gdot qd and M-factors in w are those of the state
W_SIZE = W_VALID + 1

# ============================================================== named entries of the regions
# A kernel line reads w[<region> + <stride> * i + <entry>]: region i of chain i (i = 0, 1, 2),
# entry by name.  Rows / columns are named by coordinate: Z zeta_i (m), T theta_i (rad),
# B beta_i (rad) of the chain; X x (m), Y y (m), A alpha (rad) of the platform; the two
# rows of chain i's loop constraint (eq. 16) are its X and Y components.
# -- coordinates within a (12,) vector in q order (eq. 14): q, qd, qdd, f, b, ...
Q_ZETA, Q_THETA, Q_BETA = 0, 1, 2  # + 3 i: chain i's zeta_i (m), theta_i, beta_i (rad)
Q_X, Q_Y, Q_ALPHA = 9, 10, 11  # the platform pose x, y (m), alpha (rad)
# -- W_TRIG, per chain (+ TRIG_SIZE i): cos/sin of its angles at the q of the last _terms
TRIG_SIZE = 6
TRIG_COS_THETA, TRIG_SIN_THETA = 0, 1  # cos, sin theta_i
TRIG_COS_BETA, TRIG_SIN_BETA = 2, 3  # cos, sin beta_i
TRIG_COS_ALPHA_GAMMA, TRIG_SIN_ALPHA_GAMMA = 4, 5  # cos, sin (alpha + gamma_i)
W_COS_ALPHA, W_SIN_ALPHA = W_TRIG + 3 * TRIG_SIZE, W_TRIG + 3 * TRIG_SIZE + 1  # cos, sin alpha
# -- a 3x3 chain block (+ BLK_SIZE i) of M (eq. 12, kg, kg m, kg m^2), of H^-1 or of the BDF
#    Newton matrix, row major, rows and columns (zeta_i, theta_i, beta_i)
BLK_SIZE = 9
BLK_ZZ, BLK_ZT, BLK_ZB = 0, 1, 2
BLK_TZ, BLK_TT, BLK_TB = 3, 4, 5
BLK_BZ, BLK_BT, BLK_BB = 6, 7, 8
# -- W_GC (+ GC_SIZE i): G_i, chain i's columns of G = dg/dq (eq. 16), 2x3 row major (m / m, m / rad)
GC_SIZE = 6
G_XZ, G_XT, G_XB = 0, 1, 2  # x row: cos gamma_i, -l2 sin theta_i, -l3 sin beta_i
G_YZ, G_YT, G_YB = 3, 4, 5  # y row: sin gamma_i, l2 cos theta_i, l3 cos beta_i
# -- per-chain 2-vectors in the rows of eq. 16 (+ 2 i): W_P (p_i = dg_i/dalpha, m), W_G (g_i, m),
#    W_C (-Gdot_i qd, m/s^2), multipliers lam_i (N)
ROW_X, ROW_Y = 0, 1
# -- W_WC (+ WC_SIZE i): W_i = H_i^-1 G_i^T, 3x2 row major (rows zeta, theta, beta; columns x, y)
WC_SIZE = 6
WC_ZX, WC_ZY, WC_TX, WC_TY, WC_BX, WC_BY = 0, 1, 2, 3, 4, 5
# -- W_E (+ E_SIZE i): E_i = (G_i W_i)^-1, 2x2 row major (rows and columns x, y)
E_SIZE = 4
E_XX, E_XY, E_YX, E_YY = 0, 1, 2, 3
# -- W_NI: (H_N + sum_i P_i^T E_i P_i)^-1, 3x3 row major (rows and columns x, y, alpha)
N_XX, N_XY, N_XA = 0, 1, 2
N_YX, N_YY, N_YA = 3, 4, 5
N_AX, N_AY, N_AA = 6, 7, 8
# -- W_HN: diagonal of the platform block of H (x, y, alpha: kg, kg, kg m^2)
HN_X, HN_Y, HN_A = 0, 1, 2
# -- W_SCR as _factor_m uses it (+ PT_SIZE i): chain i's part of P_i^T E_i P_i beyond E_i
PT_SIZE = 4
PT_XA, PT_YA, PT_AA, PT_OK = 0, 1, 2, 3  # (E_i p_i)_x, (E_i p_i)_y, p_i . E_i p_i, 1.0 if G_i W_i well conditioned
# -- W_K, the RK4 stages (12,) each: accelerations a1..a4, stage velocities v2, v3
K_A1, K_A2, K_A3, K_A4, K_V2, K_V3 = 0, 12, 24, 36, 48, 60
# -- W_FR, the BDF step equations: F1 (12, q order, N / N m scaled by hb^2) then F2 = g (6, m) from FR_G
FR_G = 12

STATUS_TEXT = {
    0: "ok",
    1: "Newton iteration did not converge",
    2: "singular matrix (a type-I singularity or a locked-up mechanism)",
    3: "the state became non-finite",
    4: "effort or wrench not finite",
    5: "position projection did not converge",
    6: "effort must have shape (6,) and wrench (3,)",
}
METHOD_CODE = {"kkt_rk4": 0, "bdf1": 1, "bdf2": 2}



def pack_params(robot: Any, w: np.ndarray | None = None) -> np.ndarray:
    """A workspace (W_SIZE,) holding the parameters of a :class:`pkm_sim.RobotDescription`
    (SI units), default configuration (1 ms period, one kkt_rk4 step) and a zero state."""
    if w is None:
        w = np.zeros(W_SIZE)
    r = robot
    w[P_H], w[P_A], w[P_L2], w[P_L3] = r.h, r.a, r.l2, r.l3
    w[P_M1], w[P_M2], w[P_M3], w[P_MN], w[P_IN] = r.m1, r.m2, r.m3, r.mn, r.In
    k = model_constants(r)  # the eq. 12 coefficients, as the readable model has them
    w[P_MZZ], w[P_MTT], w[P_MBB], w[P_CZT], w[P_CZB], w[P_CTB] = k.m_zz, k.m_tt, k.m_bb, k.c_zt, k.c_zb, k.c_tb
    g = np.asarray(r.gamma, dtype=float)
    w[P_CG:P_CG + 3] = np.cos(g)
    w[P_SG:P_SG + 3] = np.sin(g)
    w[P_AX:P_AX + 3] = r.a * np.cos(g + 0.5 * math.pi)
    w[P_AY:P_AY + 3] = r.a * np.sin(g + 0.5 * math.pi)
    locked = np.asarray(r.locked, dtype=bool)
    w[P_LOCK:P_LOCK + 3] = locked
    w[P_LOCKPOS:P_LOCKPOS + 3] = np.where(locked, np.cumsum(locked) - 1, -1)
    w[P_NLOCK] = locked.sum()
    w[C_DT], w[C_SUB], w[C_METHOD] = 1e-3, 1, 0
    w[C_PTOL], w[C_PMAXIT] = 1e-14, 10
    w[C_FTOL], w[C_XTOL], w[C_MAXIT] = 1e-13, 1e-14, 30
    w[C_MREF] = max(w[P_MZZ], w[P_MTT], w[P_MBB], r.mn, r.In)
    w[C_DENSE_TOL] = 1e-9
    w[C_HSHIFT] = 1.0
    return w


def kernel_vector(name: str, value: Any, n: int) -> np.ndarray:
    """A finite contiguous writable float64 (n,) copy-or-view of ``value``, as the kernels take
    their vector inputs, else a ValueError naming it ``name`` (used by every Python wrapper
    of :mod:`pkm_sim.compiled`, :mod:`pkm_sim.compiled.stepper` and :mod:`pkm_sim.compiled.closed_loop`)."""
    a = np.ascontiguousarray(as_vector(name, value, n))
    if not a.flags.writeable:  # numba would compile a read-only variant
        a = a.copy()
    return a


def as_robot(robot: Any):
    """The :class:`~pkm_sim.robot.RobotDescription` that the Python wrappers of the kernels accept as ``robot``:
    a description itself, a robot name (:func:`~pkm_sim.robot.load_robot`) or the
    :class:`~pkm_sim.dynamics.ModelConstants` of one; else a TypeError."""
    from ..robot import RobotDescription, load_robot

    if isinstance(robot, RobotDescription):
        return robot
    if isinstance(robot, str):
        return load_robot(robot)
    k = getattr(robot, "robot", None)  # pkm_sim.dynamics.ModelConstants
    if isinstance(k, RobotDescription):
        return k
    raise TypeError(f"robot: expected a RobotDescription, a robot name or ModelConstants, got {type(robot).__name__}")


#: A checksum of every integer constant of this module (the offsets: compile-time constants of the
#: kernels), part of :func:`pkm_sim.compiled.cache.backend_fingerprint`.
LAYOUT_FINGERPRINT = zlib.crc32(repr(sorted(
    (k, v) for k, v in dict(globals()).items() if k.isupper() and type(v) is int)).encode())
