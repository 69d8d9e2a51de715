"""The Jacobians A, B and J = A^-1 B of the velocity relation A Xdot = B Thetadot (eq. 7-8), and the
static deflection of the platform under a wrench through them."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import SingularConfigurationError
from ..robot import RobotDescription
from .geometry import _HALF_PI
from .inputs import _vector, _zeta

__all__ = [
    "normalized_A_rows", "normalized_A_rows_dbeta", "jacobian_matrices_batch", "jacobian_matrices",
    "jacobian", "jacobian_singular_values", "static_deflection",
]


def normalized_A_rows(robot: RobotDescription, alpha, beta: np.ndarray) -> np.ndarray:
    """The rows of A (eq. 7) divided by l3, the alpha column also by h (unit-free), shape (..., 3, 3):
    ``n_i = [cos b_i, sin b_i, sin(b_i - gamma_i - alpha - pi/2)]``.

    ``alpha`` (rad) broadcasts against ``beta`` (..., 3) (rad; pass ``pose[..., 2:3]``); unchecked.
    :func:`jacobian_matrices` scales them by [l3, l3, l3 h]; :func:`normalized_A` is the same matrix.

    >>> from pkm_sim import load_robot
    >>> r = normalized_A_rows(load_robot("3rrr"), 0.0, np.zeros(3))
    >>> np.round(r[0], 12).tolist()  # gamma_1 = -pi: [cos 0, sin 0, sin(0 + pi - 0 - pi/2)]
    [1.0, 0.0, 1.0]
    """
    return np.stack([np.cos(beta), np.sin(beta), np.sin(beta - robot.gamma - alpha - _HALF_PI)], axis=-1)


def normalized_A_rows_dbeta(robot: RobotDescription, alpha, beta: np.ndarray) -> np.ndarray:
    """d n_i / d beta_i of :func:`normalized_A_rows`: ``[-sin b_i, cos b_i, cos(b_i - gamma_i - alpha - pi/2)]``, (..., 3, 3)."""
    return np.stack([-np.sin(beta), np.cos(beta), np.cos(beta - robot.gamma - alpha - _HALF_PI)], axis=-1)


def jacobian_matrices_batch(
    robot: RobotDescription, pose: np.ndarray, theta: np.ndarray, beta: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7 (corrected) batched over leading axes, inputs unchecked: A (..., 3, 3), B (..., 3, 6).

    ``pose`` (..., 3) (m, m, rad), ``theta`` and ``beta`` (..., 3) rad, of one shape; see
    :func:`jacobian_matrices` (the validating version) for the entries and units."""
    g = robot.gamma
    l2, l3, h = robot.l2, robot.l3, robot.h
    A = normalized_A_rows(robot, pose[..., 2:3], beta) * np.array([l3, l3, l3 * h])
    B = np.zeros(beta.shape[:-1] + (3, 6))
    i = np.arange(3)
    B[..., i, i] = l2 * l3 * np.sin(beta - theta)
    B[..., i, i + 3] = l3 * np.cos(beta - g)
    return A, B


def jacobian_matrices(
    robot: RobotDescription, pose, theta, beta, zeta, *, check_stroke: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 7-8: A (3, 3) and B (3, 6) with A Xdot = B Thetadot.

    Row i (chain i):
    ``a_i = [l3 cos b_i, l3 sin b_i, l3 h sin(b_i - gamma_i - alpha - pi/2)]``
    (the last entry with the corrected minus sign, docs/model.md, item 4);
    ``b_ii = l2 l3 sin(b_i - theta_i)``, ``b_i,i+3 = l3 cos(b_i - gamma_i)``.
    Xdot = [xdot, ydot, alphadot] (m/s, m/s, rad/s); Thetadot in actuator order
    [theta1 theta2 theta3 zeta1 zeta2 zeta3] (rad/s, m/s).  Units: A columns
    m, m, m^2/rad; B columns m^2/rad (theta), m (zeta).  The zeta columns are present
    for locked chains too (their zetadot is 0).  ``zeta`` (m) is validated for a
    uniform signature; it enters A and B only through theta and beta.

    Batched use: pose, theta, beta, zeta of shape (..., 3) (broadcast against
    each other) give A (..., 3, 3) and B (..., 3, 6).
    """
    X = _vector(pose, "pose", batch=True)
    th = _vector(theta, "theta", batch=True)
    be = _vector(beta, "beta", batch=True)
    _zeta(robot, zeta, check_stroke, batch=True)
    try:
        X, th, be = np.broadcast_arrays(X, th, be)
    except ValueError:
        raise ValueError(
            f"pose, theta, beta: shapes {X.shape}, {th.shape}, {be.shape} do not broadcast together"
        ) from None
    return jacobian_matrices_batch(robot, X, th, be)


def jacobian(robot: RobotDescription, pose, theta, beta, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """Eq. 8: J = A^-1 B (3, 6) (or (..., 3, 6) batched), Xdot = J Thetadot (actuator order theta1..3, zeta1..3).

    Raises :class:`~pkm_sim.errors.SingularConfigurationError` if A is exactly
    singular (a type-II singularity).  J mixes m and rad: see :func:`type2_margin`
    for a unit-free measure.
    """
    A, B = jacobian_matrices(robot, pose, theta, beta, zeta, check_stroke=check_stroke)
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        raise SingularConfigurationError(
            f"A of eq. 7 is exactly singular at pose {np.asarray(pose).tolist()!r} (m, m, rad), theta = "
            f"{np.asarray(theta).tolist()!r}, beta = {np.asarray(beta).tolist()!r} rad (type-II singularity): "
            "J = A^-1 B does not exist"
        ) from None


def jacobian_singular_values(J: np.ndarray, robot: RobotDescription | None = None) -> np.ndarray:
    """Singular values of J (descending).  With ``robot``, only the columns of moving actuators
    (the three theta and the active zeta) are used, so a locked slider does not count.
    Mixed units (m/rad, m/m, rad/rad, rad/m): not a unit-free measure (docs/model.md, item 9)."""
    J = np.asarray(J, dtype=float)
    if robot is not None:
        cols = np.r_[np.arange(3), 3 + np.flatnonzero(np.asarray(robot.prismatic_active, dtype=bool))]
        J = J[..., cols]
    return np.linalg.svd(J, compute_uv=False)


def static_deflection(robot: RobotDescription, pose, theta, beta, stiffness: Sequence[float],
                      wrench: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The first-order static deflection under ``wrench`` [Fx, Fy, Mz] (N, N, N m) on the platform when
    each moving actuator holds its position like a spring: (dX (3,) of the pose, m, m, rad; dTheta (6,)
    of the actuators, actuator order, rad and m).

    ``stiffness`` = (k_rotary N m/rad, k_linear N/m), the controller's P gains; a locked slider is rigid.
    With J = A^-1 B (eq. 8) and K = diag(k): the actuator loads are tau = J^T w, so
    dTheta = K^-1 J^T w and dX = J dTheta = J K^-1 J^T w (the compliance of the closed loop before its
    integral action).  ``pose``, ``theta``, ``beta`` (3,) (m, m, rad; rad)."""
    X = _vector(pose, "pose")
    A, B = jacobian_matrices_batch(robot, X, _vector(theta, "theta"), _vector(beta, "beta"))
    k_rot, k_lin = (float(v) for v in stiffness)
    kinv = np.r_[np.full(3, 1.0 / k_rot), np.where(robot.prismatic_active, 1.0 / k_lin, 0.0)]
    v = np.linalg.solve(A.T, np.asarray(wrench, dtype=float))  # J^T w = B^T A^-T w
    d_theta = kinv * (B.T @ v)
    return np.linalg.solve(A, B @ d_theta), d_theta
