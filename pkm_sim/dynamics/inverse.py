"""Generalized forces (eq. 17) and the inverse dynamics with Lagrange multipliers (eq. 20)."""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import SingularConfigurationError
from ..robot import ACTUATOR_IDX, PASSIVE_IDX, POSE_IDX
from .constants import N_Q, RobotLike, as_vector, model_constants
from .inertia import bias_forces, mass_matrix
from .constraints import constraint_jacobian

__all__ = [
    "generalized_force", "IllConditionedWarning", "InverseDynamicsResult", "passive_multipliers",
    "inverse_dynamics_full", "inverse_dynamics",
]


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


class IllConditionedWarning(RuntimeWarning):
    """G_kc of eq. 20 is ill-conditioned (close to a type-II singularity)."""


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
    >>> from pkm_sim.dynamics import complete_state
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
