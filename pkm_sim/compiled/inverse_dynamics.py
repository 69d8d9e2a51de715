"""Eq. 20 (inverse dynamics, no external wrench) in compiled code: :func:`inverse_dynamics_kernel`
inside the study loop, and :class:`InverseDynamics` (the controller's feed-forward) on the dense
terms of :func:`~pkm_sim.compiled.terms.dense_terms` with preallocated buffers."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .layout import (
    BLK_SIZE, P_CG, P_IN, P_L2, P_L3, P_MN, P_SG, Q_BETA, Q_THETA, Q_ZETA, ROW_X, ROW_Y, TRIG_COS_BETA,
    TRIG_COS_THETA, TRIG_SIN_BETA, TRIG_SIN_THETA, TRIG_SIZE, W_B, W_M, W_P, W_QDS, W_QS, W_TRIG, pack_params,
)
from .jit import JIT, njit
from .numerics import solve3
from .terms import dense_terms, structured_terms

__all__ = ["inverse_dynamics_kernel", "InverseDynamics"]


@njit(**JIT)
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
    structured_terms(w, W_QS, W_QDS, True)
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


class InverseDynamics:
    """Eq. 20 (inverse dynamics, no external wrench) of one robot on the dense M, b, G of the
    kernels, with preallocated buffers: the controller's feed-forward.  The multipliers come from
    :func:`pkm_sim.dynamics.passive_multipliers`, with the singularity test of
    :func:`pkm_sim.dynamics.inverse_dynamics`."""

    def __init__(self, robot: Any) -> None:
        from ..dynamics import passive_multipliers
        from ..robot import ACTUATOR_IDX, PASSIVE_IDX

        self._w = pack_params(robot)
        self._q, self._qd = np.zeros(12), np.zeros(12)
        self._M, self._b, self._G = np.zeros((12, 12)), np.zeros(12), np.zeros((6, 12))
        self._gdq, self._g = np.zeros(6), np.zeros(6)
        self._passive = PASSIVE_IDX
        self._act = np.asarray(ACTUATOR_IDX)
        self._solve = passive_multipliers
        # first call: the kernel is loaded (from numba's cache, or compiled) at start-up, not in a period
        dense_terms(self._w, self._q, self._qd, self._M, self._b, self._G, self._gdq, self._g)

    def efforts(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Actuator efforts (6,) (N m, N) by eq. 20 at (q, qd, qdd) (12,) each."""
        self._q[:] = q  # contiguous writable float64 copies: one compiled signature
        self._qd[:] = qd
        dense_terms(self._w, self._q, self._qd, self._M, self._b, self._G, self._gdq, self._g)
        r = self._M @ np.asarray(qdd, dtype=float) + self._b  # = tau - G^T lam
        lam, _, _ = self._solve(self._G, -r[self._passive], math.inf)
        tau = r + self._G.T @ lam
        return tau[self._act]
