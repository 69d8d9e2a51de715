"""A planned motion (pose and sliders with their rates) completed to the state (q, qd, qdd) of eq. 14."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import SingularConfigurationError
from ..kinematics import inverse_kinematics
from ..robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX
from .constants import CHAIN_JOINT_IDX, N_Q, PRESCRIBED_IDX, RobotLike, as_vector, model_constants
from .constraints import constraint_bias, constraint_jacobian

__all__ = ["complete_state"]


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
    k = model_constants(robot)
    pose = as_vector("pose", pose, 3)
    pose_d = as_vector("pose_d", pose_d, 3)
    pose_dd = as_vector("pose_dd", pose_dd, 3)
    zeta = as_vector("zeta", zeta, 3)
    zeta_d = as_vector("zeta_d", zeta_d, 3)
    zeta_dd = as_vector("zeta_dd", zeta_dd, 3)
    if branches is None:
        branches = k.robot.default_branches
    theta, beta = inverse_kinematics(k.robot, pose, zeta, branches, check_stroke=check_stroke)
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
