"""Rigid-body model of the planar (P)RRR manipulators: paper eq. 9-20.

Lagrangian model in the 12 coordinates of eq. 14,

    q = [zeta1 theta1 beta1 | zeta2 theta2 beta2 | zeta3 theta3 beta3 | x y alpha]

(m for zeta, x, y; rad for the angles), with the six loop constraints of
eq. 16 and the equations of motion of eq. 17,

    M(q) qdd + b(q, qd) + G(q)^T lam = tau + Q_ext,      g(q) = 0.

Conventions (``docs/model.md``): e(phi) = [cos phi, sin phi],
A_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i), B_i = A_i + l2 e(theta_i),
C_i = B_i + l3 e(beta_i) = [x, y] + h e(alpha + gamma_i + pi/2); theta_i and
beta_i are absolute angles; chain i owns constraint rows 2i, 2i+1 (0-based).

Locked sliders (RRR chains) enter through ONE mechanism: extra constraint rows
zeta_i = 0 (:func:`lock_matrix`) appended to G (:func:`extended_constraint_jacobian`).
Their multipliers mu are the slider reactions: the lock acts on zeta_i with
the generalized force -mu_i, i.e. the effort an actuator would have to supply
there is -mu_i (the value :func:`inverse_dynamics` returns in the zeta entry of
a locked chain).  Generalized forces: ``tau`` carries the actuator efforts on
the theta and zeta rows; an external wrench [Fx, Fy, Mz] (N, N, N m) acting on
the platform at its centre enters as Q_ext on the (x, y, alpha) rows.

Every public function accepts either a :class:`~pkm_sim.robot.RobotDescription`
or the precomputed :class:`ModelConstants` of :func:`model_constants` (what the
integrators pass, so constant arrays are built once).

This is the readable reference implementation; a compiled fast path
(``pkm_sim.fast``) is tested against it.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from .errors import SingularConfigurationError
from .robot import ACTUATOR_IDX, BETA_IDX, PASSIVE_IDX, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription

__all__ = [
    "ModelConstants", "model_constants",
    "mass_matrix", "kinetic_energy", "bias_forces",
    "constraints", "constraint_jacobian", "constraint_bias",
    "lock_matrix", "extended_constraints", "extended_constraint_jacobian", "extended_constraint_bias",
    "mass_matrix_derivative_product", "bias_jacobians", "constraint_force_jacobian",
    "generalized_force", "inverse_dynamics", "inverse_dynamics_full", "InverseDynamicsResult",
    "IllConditionedWarning", "complete_state", "as_vector", "passive_multipliers",
]

N_Q = 12
#: Indices of the chain joints (theta_i, beta_i) solved for by :func:`complete_state`.
CHAIN_JOINT_IDX = np.sort(np.concatenate([THETA_IDX, BETA_IDX]))
#: Indices of the coordinates prescribed by a plan: zeta_i and the pose.
PRESCRIBED_IDX = np.sort(np.concatenate([ZETA_IDX, POSE_IDX]))


class IllConditionedWarning(RuntimeWarning):
    """G_kc of eq. 20 is ill-conditioned (close to a type-II singularity)."""


@dataclass(frozen=True)
class ModelConstants:
    """Constants of the dynamic model of one robot, computed once (SI units).

    Per-chain mass-matrix coefficients of eq. 12 (uniform rods, point mass at A_i):

    * ``m_zz = m1 + m2 + m3`` (kg), ``m_tt = m2 s2^2 + I2 + m3 l2^2`` and
      ``m_bb = m3 s3^2 + I3`` (kg m^2),
    * ``c_zt = m2 s2 + m3 l2`` and ``c_zb = m3 s3`` (kg m) couple zeta with theta and beta,
    * ``c_tb = m3 l2 s3`` (kg m^2) couples theta with beta.
    """

    robot: RobotDescription
    cos_gamma: tuple[float, float, float]
    sin_gamma: tuple[float, float, float]
    base: tuple[tuple[float, float], ...]  #: m, a e(gamma_i + pi/2): middle of each linear actuator
    m_zz: float
    m_tt: float
    m_bb: float
    c_zt: float
    c_zb: float
    c_tb: float
    lock: np.ndarray  #: (n_locked, 12) rows of lock_matrix
    locked_zeta_idx: np.ndarray  #: indices in q of the locked zeta_i
    # plain floats for the per-chain scalar code below (faster than numpy on 3-vectors)
    gamma: tuple[float, float, float]  #: rad
    l2: float  #: m
    l3: float  #: m
    h: float  #: m


RobotLike = Union[RobotDescription, ModelConstants]


def model_constants(robot: RobotLike) -> ModelConstants:
    """The :class:`ModelConstants` of ``robot`` (a RobotDescription, or already constants)."""
    if isinstance(robot, ModelConstants):
        return robot
    if not isinstance(robot, RobotDescription):
        raise TypeError(f"robot: expected a RobotDescription or ModelConstants, got {type(robot).__name__}")
    r = robot
    locked = np.flatnonzero(r.locked)
    lock = np.zeros((locked.size, N_Q))
    lock[np.arange(locked.size), ZETA_IDX[locked]] = 1.0
    lock.setflags(write=False)
    cg = tuple(math.cos(float(g)) for g in r.gamma)
    sg = tuple(math.sin(float(g)) for g in r.gamma)
    base = tuple(tuple(float(v) for v in r.base_point(i)) for i in range(3))
    lz = ZETA_IDX[locked].copy()
    lz.setflags(write=False)
    return ModelConstants(
        robot=r, cos_gamma=cg, sin_gamma=sg, base=base,
        m_zz=r.m1 + r.m2 + r.m3,
        m_tt=r.m2 * r.s2**2 + r.I2 + r.m3 * r.l2**2,
        m_bb=r.m3 * r.s3**2 + r.I3,
        c_zt=r.m2 * r.s2 + r.m3 * r.l2,
        c_zb=r.m3 * r.s3,
        c_tb=r.m3 * r.l2 * r.s3,
        lock=lock, locked_zeta_idx=lz,
        gamma=tuple(float(g) for g in r.gamma), l2=float(r.l2), l3=float(r.l3), h=float(r.h),
    )


def as_vector(name: str, value: object, n: int) -> np.ndarray:
    """``value`` as a finite float vector of length n, else a ValueError naming the parameter ``name``."""
    a = np.asarray(value, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: all entries must be finite, got {a.tolist()}")
    return a


# --------------------------------------------------------------------------- M, T, b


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


# --------------------------------------------------------------------------- g, G, Gdot qd


def constraints(robot: RobotLike, q: Sequence[float]) -> np.ndarray:
    """Loop constraints g(q) (6,), eq. 16 (m); rows 2i, 2i+1 belong to chain i (0-based).

    g_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i) + l2 e(theta_i) + l3 e(beta_i)
          - h e(alpha + gamma_i + pi/2) - [x, y].

    Example: zero at a state from inverse kinematics; moving only x by 1 mm opens every
    loop by -1 mm in x (the -[x, y] term) and by nothing in y:

    >>> import numpy as np
    >>> from pkm_sim import load_robot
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


# --------------------------------------------------------------------------- locked sliders


def lock_matrix(robot: RobotLike) -> np.ndarray:
    """L (n_locked x 12): one row selecting zeta_i per locked chain; the lock is L q = 0.

    Read-only; (0, 12) for a robot without locked chains.
    """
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


# --------------------------------------------------------------------------- derivatives for Newton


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


# --------------------------------------------------------------------------- forces and inverse dynamics


def generalized_force(robot: RobotLike, effort: Sequence[float], wrench: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """tau + Q_ext (12,) from actuator efforts and a platform wrench (eq. 17).

    ``effort`` (6,) in actuator order [theta1 theta2 theta3 zeta1 zeta2 zeta3]
    (N m, N); the zeta entries of locked chains are ignored (set to 0: the lock
    takes that load). ``wrench`` = [Fx, Fy, Mz] (N, N, N m) on the platform at its centre.
    """
    k = model_constants(robot)
    f = np.zeros(N_Q)
    f[ACTUATOR_IDX] = effort
    f[k.locked_zeta_idx] = 0.0
    f[POSE_IDX] += wrench
    return f


@dataclass(frozen=True)
class InverseDynamicsResult:
    """Result of :func:`inverse_dynamics_full` (eq. 20)."""

    effort: np.ndarray  #: (6,) actuator order [theta1 theta2 theta3 zeta1 zeta2 zeta3], N m and N
    lam: np.ndarray  #: (6,) loop multipliers of eq. 17 (N); constraint force on q is -G^T lam
    tau: np.ndarray  #: (12,) generalized actuator forces in q order (zero on passive rows)
    cond_Gkc: float  #: 2-norm condition number of G_kc (unit-dependent, >= 1)
    ill_conditioned: bool  #: cond_Gkc > cond_threshold: near a type-II singularity


def passive_multipliers(G: np.ndarray, rhs: np.ndarray, cond_threshold: float) -> tuple[np.ndarray, float, bool]:
    """Solve G_kc^T lam = rhs (eq. 20: the multipliers, N, from the passive rows k^c) with the
    conditioning of G_kc; returns (lam (6,), condition number, ill-conditioned flag beyond
    ``cond_threshold``).  Raises SingularConfigurationError if G_kc is singular."""
    GkcT = G[:, PASSIVE_IDX].T
    sv = np.linalg.svd(GkcT, compute_uv=False)
    if not np.isfinite(sv).all() or sv[-1] <= 8.0 * np.finfo(float).eps * sv[0]:
        raise SingularConfigurationError(
            "G_kc of eq. 20 is singular (det(A) = 0, a type-II singularity): "
            f"singular values {sv.tolist()}; inverse dynamics has no finite solution here"
        )
    cond = float(sv[0] / sv[-1])
    return np.linalg.solve(GkcT, rhs), cond, cond > cond_threshold


def inverse_dynamics_full(
    robot: RobotLike,
    q: Sequence[float],
    qd: Sequence[float],
    qdd: Sequence[float],
    wrench: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    cond_threshold: float = 1e4,
) -> InverseDynamicsResult:
    """Inverse dynamics by eq. 20, with the multipliers and the conditioning of G_kc.

    From the passive rows k^c (beta_i, x, y, alpha) of eq. 17,
    lam = (G_kc^T)^-1 (Q_kc - M_kc qdd - b_kc); then the active rows give
    tau_k = M_k qdd + b_k + G_k^T lam.  ``q``, ``qd``, ``qdd`` (12,) in eq. 14
    order (m, rad and their rates) must be consistent (g = 0, G qd = 0,
    G qdd = -Gdot qd) for the efforts to mean something; ``wrench`` [Fx, Fy, Mz]
    (N, N, N m) acts on the platform at its centre.  The zeta entries are
    defined for every chain (for a locked chain: the slider reaction).

    Raises :class:`~pkm_sim.SingularConfigurationError` if G_kc is singular to
    machine precision; returns large values with ``ill_conditioned = True`` when
    cond(G_kc) > ``cond_threshold``.  For the paper's robots cond(G_kc) is 17-45
    away from singularities (3PRRR on the paper path); the default 1e4 flags
    efforts some hundreds of times their regular size (the 3RRR on the paper
    path reaches 3.8e4 and 398 N m on a 1 ms grid near t = 0.26 s).
    """
    k = model_constants(robot)
    q = as_vector("q", q, N_Q)
    qd = as_vector("qd", qd, N_Q)
    qdd = as_vector("qdd", qdd, N_Q)
    w = as_vector("wrench", wrench, 3)
    if not cond_threshold > 1.0:
        raise ValueError(f"cond_threshold: expected a number > 1, got {cond_threshold!r}")
    M = mass_matrix(k, q)
    G = constraint_jacobian(k, q)
    Q = np.zeros(N_Q)
    Q[POSE_IDX] = w
    r = M @ qdd + bias_forces(k, q, qd) - Q  # = tau - G^T lam
    lam, cond, ill = passive_multipliers(G, -r[PASSIVE_IDX], cond_threshold)
    tau = r + G.T @ lam
    tau[PASSIVE_IDX] = 0.0  # zero by construction; remove rounding
    return InverseDynamicsResult(effort=tau[ACTUATOR_IDX].copy(), lam=lam, tau=tau, cond_Gkc=cond, ill_conditioned=ill)


def inverse_dynamics(
    robot: RobotLike,
    q: Sequence[float],
    qd: Sequence[float],
    qdd: Sequence[float],
    wrench: Sequence[float] = (0.0, 0.0, 0.0),
    *,
    cond_threshold: float = 1e4,
) -> np.ndarray:
    """Actuator efforts (6,) [theta1 theta2 theta3 zeta1 zeta2 zeta3] (N m, N) by eq. 20.

    See :func:`inverse_dynamics_full`; warns with :class:`IllConditionedWarning`
    when cond(G_kc) exceeds ``cond_threshold`` (the values are then large).

    Example: at rest nothing needs an effort; a pure torque Mz on the symmetric 3RRR at the
    base centre is shared equally by the three motors (threefold symmetry), and the locked
    sliders' entries are their reactions, also equal:

    >>> import numpy as np
    >>> from pkm_sim import load_robot
    >>> r = load_robot("3rrr")
    >>> q, qd, qdd = complete_state(r, [0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3)
    >>> inverse_dynamics(r, q, qd, qdd).tolist()
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    >>> e = inverse_dynamics(r, q, qd, qdd, wrench=(0.0, 0.0, 0.1))
    >>> bool(np.allclose(e[:3], e[0], rtol=1e-12) and np.allclose(e[3:], e[3], rtol=1e-12))
    True
    """
    res = inverse_dynamics_full(robot, q, qd, qdd, wrench, cond_threshold=cond_threshold)
    if res.ill_conditioned:
        warnings.warn(
            f"inverse dynamics near a type-II singularity: cond(G_kc) = {res.cond_Gkc:.3g} > {cond_threshold:.3g}; "
            f"efforts up to {np.abs(res.effort).max():.3g}",
            IllConditionedWarning,
            stacklevel=2,
        )
    return res.effort


# --------------------------------------------------------------------------- planned motion -> (q, qd, qdd)


def complete_state(
    robot: RobotLike,
    pose: Sequence[float],
    pose_d: Sequence[float],
    pose_dd: Sequence[float],
    zeta: Sequence[float],
    zeta_d: Sequence[float] = (0.0, 0.0, 0.0),
    zeta_dd: Sequence[float] = (0.0, 0.0, 0.0),
    branches: Sequence[int] | None = None,
    *,
    check_stroke: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) (each (12,)) from a planned pose X, slider positions zeta and their derivatives.

    ``pose`` = [x, y, alpha] (m, m, rad) with rates (m/s, rad/s) and
    accelerations (m/s^2, rad/s^2); ``zeta`` (m) with rates.  Positions by
    inverse kinematics (eq. 4-5, ``branches`` per chain, default the robot's);
    the chain rates theta_i, beta_i from the velocity constraint G qd = 0 and
    their accelerations from G qdd = -Gdot qd (per chain a 2x2 system that is
    singular only at a type-I singularity, sin(beta_i - theta_i) = 0, where a
    :class:`~pkm_sim.SingularConfigurationError` is raised).  ``check_stroke``
    is passed to :func:`pkm_sim.kinematics.inverse_kinematics` (zeta within the
    stroke, locked chains at 0).
    """
    from . import kinematics  # imported here: kinematics does not depend on dynamics

    k = model_constants(robot)
    pose = as_vector("pose", pose, 3)
    pose_d = as_vector("pose_d", pose_d, 3)
    pose_dd = as_vector("pose_dd", pose_dd, 3)
    zeta = as_vector("zeta", zeta, 3)
    zeta_d = as_vector("zeta_d", zeta_d, 3)
    zeta_dd = as_vector("zeta_dd", zeta_dd, 3)
    if branches is None:
        branches = k.robot.default_branches
    theta, beta = kinematics.inverse_kinematics(k.robot, pose, zeta, branches, check_stroke=check_stroke)
    q = np.empty(N_Q)
    q[ZETA_IDX], q[THETA_IDX], q[BETA_IDX], q[POSE_IDX] = zeta, theta, beta, pose
    qd = np.zeros(N_Q)
    qd[ZETA_IDX], qd[POSE_IDX] = zeta_d, pose_d
    qdd = np.zeros(N_Q)
    qdd[ZETA_IDX], qdd[POSE_IDX] = zeta_dd, pose_dd
    G = constraint_jacobian(k, q)
    Gu = G[:, CHAIN_JOINT_IDX]  # block diagonal, chain i: [l2 e'(theta_i), l3 e'(beta_i)]
    det = k.robot.l2 * k.robot.l3 * np.sin(beta - theta)
    if np.any(np.abs(det) <= 1e-12 * k.robot.l2 * k.robot.l3):
        raise SingularConfigurationError(
            f"complete_state: chain(s) {(np.flatnonzero(np.abs(det) <= 1e-12 * k.robot.l2 * k.robot.l3) + 1).tolist()} "
            f"at a type-I singularity (sin(beta - theta) = {np.sin(beta - theta).tolist()}); joint rates undefined"
        )
    Gp = G[:, PRESCRIBED_IDX]
    qd[CHAIN_JOINT_IDX] = np.linalg.solve(Gu, -Gp @ qd[PRESCRIBED_IDX])
    qdd[CHAIN_JOINT_IDX] = np.linalg.solve(Gu, -Gp @ qdd[PRESCRIBED_IDX] - constraint_bias(k, q, qd))
    return q, qd, qdd
