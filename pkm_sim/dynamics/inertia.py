"""The mass matrix M(q) (eq. 10-15), the kinetic energy (eq. 14) and the velocity forces b(q, qd) (eq. 19)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .constants import N_Q, RobotLike, model_constants

__all__ = ["mass_matrix", "kinetic_energy", "bias_forces"]


def mass_matrix(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """Mass matrix M(q), 12x12, eq. 10-15.

    Block diagonal: M_i (3x3, in [zeta_i theta_i beta_i], eq. 12) for each chain,
    then M_N = diag(m_n, m_n, I_n) (eq. 13).  With K_i1..K_i3 of eq. 10,
    M_i = [[m_zz, c_zt sin(gamma_i - theta_i), c_zb sin(gamma_i - beta_i)],
           [.,    m_tt,                        c_tb cos(theta_i - beta_i)],
           [.,    .,                           m_bb]].
    Units: kg on length rows/columns, kg m and kg m^2 on angle ones.

    Example: the platform block is diag(m_n, m_n, I_n) = diag(0.25 kg, 0.25 kg, 0.002 kg m^2)
    (Table 2) at any q:

    >>> import numpy as np
    >>> from pkm_sim import load_robot
    >>> np.diag(mass_matrix(load_robot("3rrr"), np.zeros(12)))[9:].tolist()
    [0.25, 0.25, 0.002]
    """
    k = model_constants(robot)
    qv = np.asarray(q, dtype=float).tolist()
    M = np.zeros((N_Q, N_Q))
    for i in range(3):
        th, be = qv[3 * i + 1], qv[3 * i + 2]
        m_zt = k.c_zt * math.sin(k.gamma[i] - th)
        m_zb = k.c_zb * math.sin(k.gamma[i] - be)
        m_tb = k.c_tb * math.cos(th - be)
        M[3 * i:3 * i + 3, 3 * i:3 * i + 3] = ((k.m_zz, m_zt, m_zb), (m_zt, k.m_tt, m_tb), (m_zb, m_tb, k.m_bb))
    M[9, 9] = M[10, 10] = k.robot.mn
    M[11, 11] = k.robot.In
    return M


def kinetic_energy(robot: RobotLike, q: Sequence[float], qd: Sequence[float]) -> float:
    """Kinetic energy T = 1/2 qd^T M(q) qd (J), eq. 14."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ mass_matrix(robot, q) @ qd)


def bias_forces(robot: RobotLike, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """Velocity-dependent forces b(q, qd) = Mdot qd - dT/dq (12,), eq. 19.

    Worked out from eq. 12 per chain (the platform block is constant, b_X = 0):
    b_zeta = -c_zt cos(gamma - theta) thetad^2 - c_zb cos(gamma - beta) betad^2 (N),
    b_theta = c_tb sin(theta - beta) betad^2, b_beta = -c_tb sin(theta - beta) thetad^2 (N m).
    """
    k = model_constants(robot)
    qv = np.asarray(q, dtype=float).tolist()
    vv = np.asarray(qd, dtype=float).tolist()
    out = [0.0] * N_Q
    for i in range(3):
        z, t, b = 3 * i, 3 * i + 1, 3 * i + 2
        th, be, thd2, bed2 = qv[t], qv[b], vv[t] ** 2, vv[b] ** 2
        s_tb = math.sin(th - be)
        out[z] = -k.c_zt * math.cos(k.gamma[i] - th) * thd2 - k.c_zb * math.cos(k.gamma[i] - be) * bed2
        out[t] = k.c_tb * s_tb * bed2
        out[b] = -k.c_tb * s_tb * thd2
    return np.array(out)
