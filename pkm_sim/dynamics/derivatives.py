"""Derivatives of the model terms for the Newton matrix of the BDF step (eq. 21)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .constants import N_Q, RobotLike, model_constants

__all__ = ["mass_matrix_derivative_product", "bias_jacobians", "constraint_force_jacobian"]


def mass_matrix_derivative_product(robot: RobotLike, q: Sequence[float], v: Sequence[float]) -> np.ndarray:
    """d(M(q) v)/dq (12x12) for a fixed vector v: column k is (dM/dq_k) v.

    Only theta_i and beta_i enter M, so only those columns are non-zero.
    """
    k = model_constants(robot)
    q = np.asarray(q, dtype=float).tolist()
    v = np.asarray(v, dtype=float).tolist()
    gamma = k.gamma
    D = np.zeros((N_Q, N_Q))
    for i in range(3):
        z, t, b = 3 * i, 3 * i + 1, 3 * i + 2
        th, be = q[t], q[b]
        dzt = -k.c_zt * math.cos(gamma[i] - th)  # dM_zt / dtheta
        dzb = -k.c_zb * math.cos(gamma[i] - be)  # dM_zb / dbeta
        dtb = -k.c_tb * math.sin(th - be)  # dM_tb / dtheta = -dM_tb / dbeta
        D[z, t] = dzt * v[t]
        D[t, t] = dzt * v[z] + dtb * v[b]
        D[b, t] = dtb * v[t]
        D[z, b] = dzb * v[b]
        D[t, b] = -dtb * v[b]
        D[b, b] = dzb * v[z] - dtb * v[t]
    return D


def bias_jacobians(robot: RobotLike, q: Sequence[float], qd: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """(db/dq, db/dqd), each 12x12, of :func:`bias_forces` (eq. 19)."""
    k = model_constants(robot)
    q = np.asarray(q, dtype=float).tolist()
    qd = np.asarray(qd, dtype=float).tolist()
    gamma = k.gamma
    Bq = np.zeros((N_Q, N_Q))
    Bv = np.zeros((N_Q, N_Q))
    for i in range(3):
        z, t, b = 3 * i, 3 * i + 1, 3 * i + 2
        th, be, thd, bed = q[t], q[b], qd[t], qd[b]
        s_tb, c_tb = math.sin(th - be), math.cos(th - be)
        # b_zeta = -c_zt cos(gamma - theta) thd^2 - c_zb cos(gamma - beta) bed^2
        Bq[z, t] = -k.c_zt * math.sin(gamma[i] - th) * thd**2
        Bq[z, b] = -k.c_zb * math.sin(gamma[i] - be) * bed**2
        Bv[z, t] = -2.0 * k.c_zt * math.cos(gamma[i] - th) * thd
        Bv[z, b] = -2.0 * k.c_zb * math.cos(gamma[i] - be) * bed
        # b_theta = c_tb sin(theta - beta) bed^2
        Bq[t, t] = k.c_tb * c_tb * bed**2
        Bq[t, b] = -k.c_tb * c_tb * bed**2
        Bv[t, b] = 2.0 * k.c_tb * s_tb * bed
        # b_beta = -c_tb sin(theta - beta) thd^2
        Bq[b, t] = -k.c_tb * c_tb * thd**2
        Bq[b, b] = k.c_tb * c_tb * thd**2
        Bv[b, t] = -2.0 * k.c_tb * s_tb * thd
    return Bq, Bv


def constraint_force_jacobian(robot: RobotLike, q: Sequence[float], lam: Sequence[float]) -> np.ndarray:
    """d(G(q)^T lam)/dq (12x12) for fixed loop multipliers lam (6,).

    Diagonal: -l2 e(theta_i).lam_i, -l3 e(beta_i).lam_i on theta_i, beta_i, and
    sum_i h e(alpha + gamma_i + pi/2).lam_i on alpha (lam_i = lam[2i:2i+2]).
    The lock rows are constant and contribute nothing.
    """
    k = model_constants(robot)
    q = np.asarray(q, dtype=float).tolist()
    lam = np.asarray(lam, dtype=float).tolist()
    D = np.zeros((N_Q, N_Q))
    daa = 0.0
    for i in range(3):
        lx, ly = lam[2 * i], lam[2 * i + 1]
        t, b = 3 * i + 1, 3 * i + 2
        phi = q[11] + k.gamma[i] + 0.5 * math.pi
        D[t, t] = -k.l2 * (math.cos(q[t]) * lx + math.sin(q[t]) * ly)
        D[b, b] = -k.l3 * (math.cos(q[b]) * lx + math.sin(q[b]) * ly)
        daa += k.h * (math.cos(phi) * lx + math.sin(phi) * ly)
    D[11, 11] = daa
    return D
