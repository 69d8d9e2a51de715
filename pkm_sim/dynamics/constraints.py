"""The loop constraints g(q) (eq. 16), their Jacobian G and Gdot qd, and the slider locks L q = 0 of the
locked chains appended to them."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .constants import N_Q, RobotLike, model_constants

__all__ = [
    "constraints", "constraint_jacobian", "constraint_bias", "lock_matrix", "extended_constraints",
    "extended_constraint_jacobian", "extended_constraint_bias",
]


def constraints(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """Loop constraints g(q) (6,), eq. 16 (m); rows 2i, 2i+1 belong to chain i (0-based).

    g_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i) + l2 e(theta_i) + l3 e(beta_i)
          - h e(alpha + gamma_i + pi/2) - [x, y].

    Example: zero at a state from inverse kinematics; moving only x by 1 mm opens every
    loop by -1 mm in x (the -[x, y] term) and by nothing in y:

    >>> import numpy as np
    >>> from pkm_sim import load_robot
    >>> from pkm_sim.dynamics import complete_state
    >>> r = load_robot("3rrr")
    >>> q, _, _ = complete_state(r, [0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3)
    >>> float(np.abs(constraints(r, q)).max()) < 1e-15
    True
    >>> q[9] += 1e-3
    >>> (np.round(constraints(r, q), 12) + 0.0).tolist()  # + 0.0: no signed zeros
    [-0.001, 0.0, -0.001, 0.0, -0.001, 0.0]
    """
    k = model_constants(robot)
    qv = np.asarray(q, dtype=float).tolist()
    x, y, al = qv[9], qv[10], qv[11]
    out = [0.0] * 6
    for i in range(3):
        ze, th, be = qv[3 * i], qv[3 * i + 1], qv[3 * i + 2]
        phi = al + k.gamma[i] + 0.5 * math.pi
        out[2 * i] = (k.base[i][0] + ze * k.cos_gamma[i] + k.l2 * math.cos(th) + k.l3 * math.cos(be)
                      - k.h * math.cos(phi) - x)
        out[2 * i + 1] = (k.base[i][1] + ze * k.sin_gamma[i] + k.l2 * math.sin(th) + k.l3 * math.sin(be)
                          - k.h * math.sin(phi) - y)
    return np.array(out)


def constraint_jacobian(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """G = dg/dq (6x12), analytic, the Jacobian of eq. 16.

    Chain i rows: d/dzeta_i = e(gamma_i), d/dtheta_i = l2 e'(theta_i),
    d/dbeta_i = l3 e'(beta_i), d/d[x, y] = -I, d/dalpha = -h e'(alpha + gamma_i + pi/2),
    with e'(phi) = [-sin phi, cos phi].
    """
    k = model_constants(robot)
    qv = np.asarray(q, dtype=float).tolist()
    rows = []
    for i in range(3):
        z, t, b = 3 * i, 3 * i + 1, 3 * i + 2
        phi = qv[11] + k.gamma[i] + 0.5 * math.pi
        rx, ry = [0.0] * N_Q, [0.0] * N_Q
        rx[z], ry[z] = k.cos_gamma[i], k.sin_gamma[i]
        rx[t], ry[t] = -k.l2 * math.sin(qv[t]), k.l2 * math.cos(qv[t])
        rx[b], ry[b] = -k.l3 * math.sin(qv[b]), k.l3 * math.cos(qv[b])
        rx[9], ry[10] = -1.0, -1.0
        rx[11], ry[11] = k.h * math.sin(phi), -k.h * math.cos(phi)
        rows += [rx, ry]
    return np.array(rows)


def constraint_bias(robot: RobotLike, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """Gdot(q, qd) qd (6,), m/s^2: the velocity part of d^2 g / dt^2.

    Chain i: -l2 e(theta_i) thetad_i^2 - l3 e(beta_i) betad_i^2 + h e(alpha + gamma_i + pi/2) alphad^2.
    """
    k = model_constants(robot)
    qv = np.asarray(q, dtype=float).tolist()
    vv = np.asarray(qd, dtype=float).tolist()
    ald2 = vv[11] ** 2
    out = [0.0] * 6
    for i in range(3):
        th, be, thd2, bed2 = qv[3 * i + 1], qv[3 * i + 2], vv[3 * i + 1] ** 2, vv[3 * i + 2] ** 2
        phi = qv[11] + k.gamma[i] + 0.5 * math.pi
        out[2 * i] = -k.l2 * math.cos(th) * thd2 - k.l3 * math.cos(be) * bed2 + k.h * math.cos(phi) * ald2
        out[2 * i + 1] = -k.l2 * math.sin(th) * thd2 - k.l3 * math.sin(be) * bed2 + k.h * math.sin(phi) * ald2
    return np.array(out)


def lock_matrix(robot: RobotLike) -> np.ndarray:
    """L (n_locked x 12, read-only): one row selecting zeta_i per locked chain; the lock is L q = 0."""
    return model_constants(robot).lock


def extended_constraints(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """[g(q); L q] (6 + n_locked,), m: loop constraints and slider locks."""
    k = model_constants(robot)
    g = constraints(k, q)
    return np.concatenate([g, np.asarray(q, dtype=float)[k.locked_zeta_idx]]) if k.lock.shape[0] else g


def extended_constraint_jacobian(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """[G(q); L] ((6 + n_locked) x 12): the constraint Jacobian of the forward dynamics."""
    k = model_constants(robot)
    G = constraint_jacobian(k, q)
    return np.vstack([G, k.lock]) if k.lock.shape[0] else G


def extended_constraint_bias(robot: RobotLike, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """[Gdot qd; 0] (6 + n_locked,), m/s^2 (L is constant)."""
    k = model_constants(robot)
    c = constraint_bias(k, q, qd)
    return np.concatenate([c, np.zeros(k.lock.shape[0])]) if k.lock.shape[0] else c
