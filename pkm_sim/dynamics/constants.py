"""The constants of the dynamic model of one robot (the coefficients of eq. 12), computed once, and the
input check of the model's vectors."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ..robot import BETA_IDX, POSE_IDX, RobotDescription, THETA_IDX, ZETA_IDX

__all__ = ["N_Q", "CHAIN_JOINT_IDX", "PRESCRIBED_IDX", "ModelConstants", "RobotLike", "model_constants", "as_vector"]


N_Q = 12


#: Indices of the chain joints (theta_i, beta_i) solved for by :func:`complete_state`.
CHAIN_JOINT_IDX = np.sort(np.concatenate([THETA_IDX, BETA_IDX]))


#: Indices of the coordinates prescribed by a plan: zeta_i and the pose.
PRESCRIBED_IDX = np.sort(np.concatenate([ZETA_IDX, POSE_IDX]))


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
