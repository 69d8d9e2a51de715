"""The coordinate frames of the mechanism, for tf2 (``/tf``, ``/tf_static``): ROS-free.

A closed-chain robot has no URDF tree (three chains meet at the platform), so every frame
is given in the base frame (the simulator's ``frame_id``, default ``world``) directly.
Each frame is planar: a translation (x, y) in the base plane (z = 0) and a rotation
``yaw`` about z.  Names (chains 1-based, like ``JOINT_NAMES``):

==============  =========================  ================================================
frame           origin                     x-axis along
==============  =========================  ================================================
``rail_i``      middle of rail i,          the rail, gamma_i (static: ``/tf_static``)
                a e(gamma_i + pi/2)
``carriage_i``  A_i (slider carriage)      the rail, gamma_i
``link2_i``     A_i                        link A_i B_i, theta_i (B_i = origin + l2 x)
``link3_i``     B_i                        link B_i C_i, beta_i (C_i = origin + l3 x)
``platform``    the pose (x, y)            alpha (the platform's own x-axis)
==============  =========================  ================================================

The points come from :func:`pkm_sim.kinematics.chain_points` (A_i, B_i, C_i); nothing is
re-derived here.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import kinematics as kin
from .robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription

__all__ = ["PLATFORM_FRAME", "DYNAMIC_FRAMES", "STATIC_FRAMES", "Frames", "dynamic_frames", "static_frames"]

PLATFORM_FRAME = "platform"
#: Child frame names of ``/tf``, in the order of :func:`dynamic_frames`.
DYNAMIC_FRAMES: tuple[str, ...] = (
    *(f"carriage_{i}" for i in (1, 2, 3)),
    *(f"link2_{i}" for i in (1, 2, 3)),
    *(f"link3_{i}" for i in (1, 2, 3)),
    PLATFORM_FRAME,
)
#: Child frame names of ``/tf_static``, in the order of :func:`static_frames`.
STATIC_FRAMES: tuple[str, ...] = tuple(f"rail_{i}" for i in (1, 2, 3))


class Frames(NamedTuple):
    """Planar frames in the base frame: ``names`` (N,), ``xy`` (N, 2) m, ``yaw`` (N,) rad."""

    names: tuple[str, ...]
    xy: np.ndarray
    yaw: np.ndarray


def dynamic_frames(robot: RobotDescription, q: np.ndarray) -> Frames:
    """The moving frames (:data:`DYNAMIC_FRAMES`) at the configuration ``q`` (12,) (eq. 14 order).

    The chain frames are built from the chain side (A_i, B_i from zeta, theta; link3 from beta),
    the platform frame from the pose: when the loops close, link3_i's origin + l3 along its
    x-axis is the platform point C_i.
    """
    q = np.asarray(q, dtype=float)
    pose = q[POSE_IDX]
    theta, beta = q[THETA_IDX], q[BETA_IDX]
    A, B, _ = kin.chain_points(robot, pose, theta, beta, q[ZETA_IDX], check_stroke=False)
    xy = np.concatenate((A, A, B, pose[None, :2]))
    yaw = np.concatenate((np.asarray(robot.gamma, dtype=float), theta, beta, pose[2:3]))
    return Frames(DYNAMIC_FRAMES, xy, yaw)


def static_frames(robot: RobotDescription) -> Frames:
    """The fixed frames (:data:`STATIC_FRAMES`): each rail's middle (A_i at zeta_i = 0), along gamma_i."""
    xy = kin.base_points(robot, np.zeros(3), check_stroke=False)
    return Frames(STATIC_FRAMES, np.asarray(xy, dtype=float), np.asarray(robot.gamma, dtype=float).copy())
