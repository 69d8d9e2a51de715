"""The objective phi of the redundancy resolution (paper section 3, unit-free; docs/model.md,
item 9): the chains' kinematics and the type-II determinant at a pose for many slider vectors
(:func:`evaluate_chains`), the terms of phi (:func:`phi_terms`) and their gradient in zeta."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pkm_sim import kinematics as K
from pkm_sim.errors import ConfigError
from pkm_sim.numerics import det3
from pkm_sim.robot import RobotDescription

__all__ = ["ChainEvaluation", "evaluate_chains", "MEASURES", "PhiParams", "leg_reach_factor", "phi_terms", "ScalarPhi"]

@dataclass(frozen=True)
class ChainEvaluation:
    """Kinematics of the three chains at one pose and N slider vectors (arrays (N, 3) or (N,)).

    ``cos_q`` = cos(beta_i - theta_i) = (|A_i C_i|^2 - l2^2 - l3^2) / (2 l2 l3), defined for every
    zeta (|cos_q| > 1 means unreachable); ``sin2`` = 1 - cos_q^2 = sin^2(beta_i - theta_i) where
    reachable, negative beyond the reach limit (smooth through it).  theta, beta (rad) and
    det_n = det(A) / (l3^3 h) are NaN where a chain is unreachable.  The *_dzeta fields are the
    partial derivatives with respect to zeta_i of the own chain (1/m), the pose held fixed.
    """

    reachable: np.ndarray  # (N,) bool, all chains
    cos_q: np.ndarray
    sin2: np.ndarray
    theta: np.ndarray
    beta: np.ndarray
    det_n: np.ndarray  # (N,)
    dsin2_dzeta: np.ndarray
    ddet_dzeta: np.ndarray  # (N, 3), NaN where unreachable


def evaluate_chains(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray,
                    branches: Sequence[int]) -> ChainEvaluation:
    """IK (eq. 2-5), det of the normalised A (eq. 7) and their zeta-derivatives, vectorised, no exceptions.

    pose (3,) (m, m, rad); zeta (N, 3) m (not checked against the stroke).

    With the pose fixed, chain i is a two-link loop from A_i(zeta_i) to the fixed C_i;
    differentiating B_i + l3 e(beta_i) = C_i along e(theta_i) gives
    d beta_i / d zeta_i = cos(gamma_i - theta_i) / (l3 sin(beta_i - theta_i)) (:func:`~pkm_sim.kinematics.beta_rate_by_zeta`),
    and
    d det_n / d beta_i is det_n with row i replaced by its beta-derivative
    [-sin beta_i, cos beta_i, sin(beta_i - gamma_i - alpha)].
    """
    Z = np.atleast_2d(np.asarray(zeta, dtype=float))
    al = float(pose[2])
    r = K.rho(robot, np.asarray(pose, dtype=float), Z, check_stroke=False)  # (N, 3, 2), eq. 2
    cos_q, sin2, dsin2 = K.elbow_cosine(robot, r)
    e1, e2, e3 = K.ik_coefficients(robot, r)  # eq. 3
    disc = K.ik_discriminant(e1, e2, e3)
    reach_c = disc >= 0.0
    with np.errstate(invalid="ignore"):
        theta = K.theta_eq4(e1, e2, e3, np.where(reach_c, disc, np.nan), np.asarray(branches, dtype=float))
        beta = K.beta_eq5(robot, r, theta)
    ok = np.all(reach_c, axis=-1)
    # normalised rows of A (eq. 7) and their beta-derivatives, (N, 3, 3) each
    rows_n = K.normalized_A_rows(robot, al, beta)
    rows_m = K.normalized_A_rows_dbeta(robot, al, beta)
    n0, n1, n2 = rows_n[..., 0], rows_n[..., 1], rows_n[..., 2]
    m0, m1, m2 = rows_m[..., 0], rows_m[..., 1], rows_m[..., 2]

    rows = [(n0[:, i], n1[:, i], n2[:, i]) for i in range(3)]
    drows = [(m0[:, i], m1[:, i], m2[:, i]) for i in range(3)]
    det_n = det3(*rows)
    dbeta = K.beta_rate_by_zeta(robot, theta, beta)
    ddet = np.empty_like(Z)
    for i in range(3):
        rr = list(rows)
        rr[i] = drows[i]
        ddet[:, i] = det3(*rr) * dbeta[:, i]
    det_n = np.where(ok, det_n, np.nan)
    ddet[~ok] = np.nan
    return ChainEvaluation(ok, cos_q, sin2, theta, beta, det_n, dsin2, ddet)


MEASURES = ("det", "log_det", "sigma")


@dataclass(frozen=True)
class PhiParams:
    """Parameters of phi (all unit-free); see :func:`phi_terms` for the formula.

    measure: type-II margin m: ``det`` = |det(A)| / (l3^3 h) (default; smooth away from 0),
      ``log_det``: log of the combined margin (a barrier; its gradient grows as it shrinks),
      ``sigma``: smallest singular value of the normalised A (rows / l3, alpha column / h; not
      smooth where singular values cross; gradient by finite differences only).
    leg_reach_threshold s1: below the leg reach measure |sin(beta_i - theta_i)| = s1 the reach factor w_i < 1 (legs near
      stretched/folded, det B = 0, the reach limit of IK).
    margin_target M*: > 0 makes the margin term a one-sided barrier -((M* - M)_+ / M*)^2 that acts
      only while the combined margin M < M* (the sliders do not chase a far maximiser while the
      margin is ample); 0 (default) uses M itself (not with ``log_det``).
    weight_type2 w2: weight of the margin term.
    weight_leg_reach w1: weight of the additive reach penalty, which pulls a chain that is near or
      beyond its reach limit back (also where IK has no solution).
    """

    measure: str = "det"
    margin_target: float = 0.0
    weight_type2: float = 1.0
    weight_leg_reach: float = 1.0
    leg_reach_threshold: float = 0.3

    def validate(self) -> None:
        if self.measure not in MEASURES:
            raise ConfigError(f"parameter 'measure' has value {self.measure!r}; valid: one of {list(MEASURES)}")
        for k, lo, hi in (("margin_target", 0.0, 10.0), ("weight_type2", 0.0, 1e6), ("weight_leg_reach", 0.0, 1e6),
                          ("leg_reach_threshold", 1e-3, 1.0)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(f"parameter {k!r} has value {v!r}; valid: a number in [{lo}, {hi}] (unit-free)")
        if self.measure == "log_det" and self.margin_target > 0.0:
            raise ConfigError("parameter 'margin_target' must be 0 with measure 'log_det' (the log is a barrier already)")


def leg_reach_factor(sin2: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """w(u) = u/u0 (2 - u/u0) for u = sin^2(beta - theta) < u0 = threshold^2, else 1; and dw/du.

    w(0) = 0 at the reach limit, w(u0) = 1 with zero slope (C1); continued linearly-negative below 0.
    """
    u0 = threshold * threshold
    r = sin2 / u0
    w = np.where(r < 1.0, r * (2.0 - r), 1.0)
    dw = np.where(r < 1.0, (2.0 - 2.0 * r) / u0, 0.0)
    return w, dw


def phi_terms(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray, branches: Sequence[int],
              p: PhiParams, active: np.ndarray, gradient: bool = True):
    """phi(zeta) at a fixed pose, its analytic gradient (1/m) and the combined margin, for N slider vectors.

    Combined margin M = m * prod_{active i} w(sin^2(beta_i - theta_i)) (m the type-II margin,
    w of :func:`leg_reach_factor`): equal to m away from the legs' reach limits and going to 0 at a
    leg's reach limit, which also cancels the 1/sin growth of d beta / d zeta there.

    phi = w2 T2(M) - w1 sum_active ((u0 - sin^2_i)_+ / u0)^2 with T2(M) = M (``det``, ``sigma``),
    log M (``log_det``) or -((M* - M)_+ / M*)^2 (margin_target M* > 0).  Where a chain is
    unreachable M is taken as 0 (T2 at its worst, no gradient from it) and the reach penalty
    alone drives zeta back.  Locked chains have zero gradient.
    Returns (phi (N,), grad (N, 3) (zeros for ``sigma``), M (N,), m (N,), ChainEvaluation).
    """
    ev = evaluate_chains(robot, pose, zeta, branches)
    ok = ev.reachable
    if p.measure == "sigma":
        m = np.zeros(ok.shape)
        if np.any(ok):
            m[ok] = K.sigma_min_normalized(K.normalized_A_rows(robot, float(pose[2]), ev.beta[ok]))
        dm = np.zeros_like(ev.ddet_dzeta)
    else:
        det = np.where(ok, ev.det_n, 0.0)
        m = np.abs(det)
        dm = np.where(ok[:, None], np.sign(det)[:, None] * np.nan_to_num(ev.ddet_dzeta), 0.0)
    w, dw = leg_reach_factor(ev.sin2, p.leg_reach_threshold)
    w = np.where(active, w, 1.0)
    dw = np.where(active, dw, 0.0)
    W = np.prod(w, axis=-1)
    M = np.where(ok, m * W, 0.0)
    # d(m W)/dzeta_i = dm_i W + m (W / w_i) dw_i dsin2_i; W / w_i as the product of the other two
    others = np.stack([w[:, 1] * w[:, 2], w[:, 0] * w[:, 2], w[:, 0] * w[:, 1]], axis=-1)
    dM = np.where(ok[:, None], dm * W[:, None] + m[:, None] * others * dw * ev.dsin2_dzeta, 0.0)
    if p.measure == "log_det":
        pos = M > 0.0
        T2 = np.where(pos, np.log(np.where(pos, M, 1.0)), -1e3)
        dT2 = np.where(pos[:, None], dM / np.where(pos, M, 1.0)[:, None], 0.0)
    elif p.margin_target > 0.0:
        short = np.maximum(p.margin_target - M, 0.0) / p.margin_target
        T2 = -short * short
        dT2 = (2.0 * short / p.margin_target)[:, None] * dM
    else:
        T2, dT2 = M, dM
    u0 = p.leg_reach_threshold ** 2
    lack = np.where(active, np.maximum(u0 - ev.sin2, 0.0) / u0, 0.0)
    T1 = -p.weight_leg_reach * np.sum(lack * lack, axis=-1)
    dT1 = p.weight_leg_reach * 2.0 * lack / u0 * ev.dsin2_dzeta
    phi = p.weight_type2 * T2 + T1
    grad = np.where(active, p.weight_type2 * dT2 + dT1, 0.0) if gradient else np.zeros_like(dT1)
    return phi, grad, M, m, ev


class ScalarPhi:
    """The analytic gradient of :func:`phi_terms` for one slider vector, in plain floats.

    Same formulas as :func:`evaluate_chains` / :func:`phi_terms` (tested equal); the gradient flow
    calls it once per integration step, where numpy's per-call overhead would dominate.
    """

    def __init__(self, robot: RobotDescription, branches: Sequence[int], p: PhiParams, active: np.ndarray) -> None:
        self.chains = K.ScalarChains(robot, branches)  # eq. 2-5 and the rows of A, scalar
        self.l2, self.l3 = robot.l2, robot.l3
        self.p = p
        self.u0 = p.leg_reach_threshold ** 2
        self.active = [bool(v) for v in active]

    def grad(self, pose: Sequence[float], zeta: Sequence[float]) -> list[float]:
        l2, l3, ch = self.l2, self.l3, self.chains
        x, y, al = float(pose[0]), float(pose[1]), float(pose[2])
        p, u0 = self.p, self.u0
        ok = True
        n = []
        dn = []
        dbeta = [0.0, 0.0, 0.0]
        sin2 = [0.0, 0.0, 0.0]
        dsin2 = [0.0, 0.0, 0.0]
        for i in range(3):
            rx, ry = ch.rho(i, x, y, al, zeta[i])
            c = (rx * rx + ry * ry - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
            sin2[i] = 1.0 - c * c
            dsin2[i] = 2.0 * c * (rx * ch.cg[i] + ry * ch.sg[i]) / (l2 * l3)
            disc, th, be = ch.ik(i, rx, ry)
            if disc < 0.0:
                ok = False
                continue
            row, drow = ch.a_row(i, al, be)
            n.append(row)
            dn.append(drow)
            sbt = math.sin(be - th)
            dbeta[i] = math.cos(ch.g[i] - th) / (l3 * sbt) if sbt != 0.0 else 0.0
        grad = [0.0, 0.0, 0.0]
        if ok:
            det = det3(n[0], n[1], n[2])
            sgn = 1.0 if det > 0.0 else (-1.0 if det < 0.0 else 0.0)
            m = abs(det)
            dm = [sgn * det3(dn[0], n[1], n[2]) * dbeta[0], sgn * det3(n[0], dn[1], n[2]) * dbeta[1],
                  sgn * det3(n[0], n[1], dn[2]) * dbeta[2]]
            w = [1.0, 1.0, 1.0]
            dw = [0.0, 0.0, 0.0]
            for i in range(3):
                if self.active[i]:
                    r = sin2[i] / u0
                    if r < 1.0:
                        w[i] = r * (2.0 - r)
                        dw[i] = (2.0 - 2.0 * r) / u0
            W = w[0] * w[1] * w[2]
            others = (w[1] * w[2], w[0] * w[2], w[0] * w[1])
            M = m * W
            dM = [dm[i] * W + m * others[i] * dw[i] * dsin2[i] for i in range(3)]
            if p.measure == "log_det":
                f = 1.0 / M if M > 0.0 else 0.0
            elif p.margin_target > 0.0:
                short = max(p.margin_target - M, 0.0) / p.margin_target
                f = 2.0 * short / p.margin_target
            else:
                f = 1.0
            for i in range(3):
                grad[i] = p.weight_type2 * f * dM[i]
        for i in range(3):
            if not self.active[i]:
                grad[i] = 0.0
                continue
            lack = max(u0 - sin2[i], 0.0) / u0
            grad[i] += p.weight_leg_reach * 2.0 * lack / u0 * dsin2[i]
        return grad
