"""The dense model terms and the accelerations computed by the kernels, for callers outside them.

Array conventions (float64): ``q``, ``qd`` (12,) in eq. 14 order
``[zeta1 theta1 beta1 | ... | x y alpha]`` (m, rad and rates); ``effort`` (6,) in the
actuator order of eq. 8 ``[theta1 theta2 theta3 zeta1 zeta2 zeta3]`` (N m, N; the
zeta entries of locked chains are ignored); ``wrench`` (3,) ``[Fx, Fy, Mz]``
(N, N, N m) on the platform at its centre.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..errors import ConvergenceError
from .layout import (
    C_DENSE_TOL, P_LOCK, P_LOCKPOS, P_NLOCK, STATUS_TEXT, W_F, W_LAM, W_MU, W_QDS, W_QS, W_X, as_robot,
    kernel_vector, pack_params,
)
from .jit import JIT, njit
from .solve import kkt_accelerations, lock_residuals, set_forces
from .terms import dense_terms

__all__ = ["model_terms", "mass_matrix", "bias_forces", "constraints", "constraint_jacobian", "constraint_bias",
           "accelerations"]


@njit(**JIT)
def _accel_kernel(w, q, qd, effort, wrench, force_dense, qdd, lam):
    """Compiled twin of :func:`pkm_sim.integrators.kkt_accelerations` (eq. 17 with G qdd =
    -Gdot qd, the lock rows included): accelerations and multipliers (6 + n_locked) at
    (q, qd) under effort/wrench (through :func:`set_forces`, the twin of
    :func:`pkm_sim.dynamics.generalized_force`); ``force_dense`` uses the
    dense fallback path (for tests).  Returns the status."""
    st = set_forces(w, effort, wrench)
    if st != 0:
        return st
    w[C_DENSE_TOL] = 1e300 if force_dense else w[C_DENSE_TOL]
    for k in range(12):
        w[W_QS + k] = q[k]
        w[W_QDS + k] = qd[k]
    st = kkt_accelerations(w, W_QS, W_QDS, W_X)
    if st != 0:
        return st
    for k in range(12):
        qdd[k] = w[W_X + k]
    for k in range(6):
        lam[k] = w[W_LAM + k]
    lock_residuals(w, W_F, W_X, W_LAM, W_MU)
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            lam[6 + int(w[P_LOCKPOS + i])] = w[W_MU + i]
    return 0


def model_terms(robot: Any, q: Sequence[float], qd: Sequence[float]) -> dict[str, np.ndarray]:
    """Dense model terms computed by the kernels at q (12,) (m, rad) and qd (12,) (m/s, rad/s):
    ``M`` (12x12, eq. 15), ``b`` (12, eq. 19, N and N m), ``G`` (6x12, Jacobian of eq. 16),
    ``gdot_qd`` (6, Gdot qd, m/s^2) and ``g`` (6, eq. 16, m)."""
    w = pack_params(as_robot(robot))
    out = dict(M=np.zeros((12, 12)), b=np.zeros(12), G=np.zeros((6, 12)), gdot_qd=np.zeros(6), g=np.zeros(6))
    dense_terms(w, kernel_vector("q", q, 12), kernel_vector("qd", qd, 12), out["M"], out["b"], out["G"], out["gdot_qd"], out["g"])
    return out


def mass_matrix(robot: Any, q: Sequence[float]) -> np.ndarray:
    """M(q) (12x12; kg, kg m, kg m^2), eq. 10-15."""
    return model_terms(robot, q, np.zeros(12))["M"]


def bias_forces(robot: Any, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """b(q, qd) = Mdot qd - dT/dq (12,), eq. 19 (N, N m)."""
    return model_terms(robot, q, qd)["b"]


def constraints(robot: Any, q: Sequence[float]) -> np.ndarray:
    """g(q) (6,), eq. 16 (m)."""
    return model_terms(robot, q, np.zeros(12))["g"]


def constraint_jacobian(robot: Any, q: Sequence[float]) -> np.ndarray:
    """G = dg/dq (6x12)."""
    return model_terms(robot, q, np.zeros(12))["G"]


def constraint_bias(robot: Any, q: Sequence[float], qd: Sequence[float]) -> np.ndarray:
    """Gdot qd (6,), m/s^2."""
    return model_terms(robot, q, qd)["gdot_qd"]


def accelerations(
    robot: Any, q: Sequence[float], qd: Sequence[float], effort: Sequence[float],
    wrench: Sequence[float] = (0.0, 0.0, 0.0), *, dense: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Index-1 KKT forward dynamics at (q, qd) under ``effort`` (6,) (actuator order, N m, N)
    and ``wrench`` (3,) (N, N, N m): ``(qdd (12,), lam (6 + n_locked,))``, the multipliers of
    [g; L q] as in :func:`pkm_sim.integrators.kkt_accelerations`.  ``dense`` forces the
    dense 6x6 fallback solver (for tests)."""
    r = as_robot(robot)
    w = pack_params(r)
    qdd = np.zeros(12)
    lam = np.zeros(6 + int(w[P_NLOCK]))
    st = _accel_kernel(w, kernel_vector("q", q, 12), kernel_vector("qd", qd, 12), kernel_vector("effort", effort, 6),
                       kernel_vector("wrench", wrench, 3), bool(dense), qdd, lam)
    if st != 0:
        raise ConvergenceError(f"accelerations: {STATUS_TEXT.get(st, st)} at q = {np.asarray(q).tolist()}")
    return qdd, lam
