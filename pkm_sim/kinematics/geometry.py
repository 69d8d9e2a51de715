"""The points of the chains and the leg vectors rho_i (eq. 2), and the points for drawing."""
from __future__ import annotations

import math

import numpy as np

from ..robot import RobotDescription
from .inputs import _vector, _zeta

__all__ = ["base_points", "platform_points", "rho", "chain_points"]


_HALF_PI = 0.5 * math.pi


def _e(phi: np.ndarray) -> np.ndarray:
    """Unit vector e(phi) = [cos phi, sin phi], shape phi.shape + (2,)."""
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def _base_points(robot: RobotDescription, zeta: np.ndarray) -> np.ndarray:
    g = robot.gamma
    return robot.a * _e(g + _HALF_PI) + zeta[..., None] * _e(g)


def _platform_points(robot: RobotDescription, pose: np.ndarray) -> np.ndarray:
    phi = pose[..., 2:3] + robot.gamma + _HALF_PI  # (..., 3)
    return pose[..., None, :2] + robot.h * _e(phi)


def base_points(robot: RobotDescription, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """A_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i), m, shape (..., 3, 2) for zeta (..., 3) in m."""
    return _base_points(robot, _zeta(robot, zeta, check_stroke, batch=True))


def platform_points(robot: RobotDescription, pose) -> np.ndarray:
    """C_i = [x, y] + h e(alpha + gamma_i + pi/2) (eq. 6 corrected), m, (..., 3, 2), of pose (..., 3)."""
    return _platform_points(robot, _vector(pose, "pose", batch=True))


def _rho(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    return _platform_points(robot, pose) - _base_points(robot, zeta)


def rho(robot: RobotDescription, pose, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """Eq. 2: rho_i = A_i C_i (m, (..., 3, 2)) for ``pose`` (..., 3) (m, m, rad) and ``zeta`` (..., 3) (m)."""
    return _rho(robot, _vector(pose, "pose", batch=True), _zeta(robot, zeta, check_stroke, batch=True))


def chain_points(
    robot: RobotDescription, pose, theta, beta, zeta, *, check_stroke: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint points A_i, B_i, C_i (each (3, 2), m) of the three chains.

    A_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i), B_i = A_i + l2 e(theta_i),
    C_i = B_i + l3 e(beta_i) (from the chain side; equals the platform point
    [x, y] + h e(alpha + gamma_i + pi/2) when the loops close).  ``pose`` is
    validated but only the chains are used.
    """
    _vector(pose, "pose")
    th = _vector(theta, "theta")
    be = _vector(beta, "beta")
    z = _zeta(robot, zeta, check_stroke)
    A = _base_points(robot, z)
    B = A + robot.l2 * _e(th)
    return A, B, B + robot.l3 * _e(be)
