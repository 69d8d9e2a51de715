"""Closed-form inverse kinematics with branch choice (eq. 1-5), vectorised and (:class:`ScalarChains`)
in plain floats for per-step loops."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import UnreachablePoseError
from ..numerics import wrap_angle
from ..robot import RobotDescription
from .geometry import _HALF_PI, _rho
from .inputs import _branches, _vector, _zeta

__all__ = [
    "ik_coefficients", "ik_discriminant", "theta_eq4", "beta_eq5", "elbow_cosine", "beta_rate_by_zeta",
    "inverse_kinematics", "ScalarChains",
]


def ik_coefficients(robot: RobotDescription, rho_i: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 3: e1 sin(theta_i) + e2 cos(theta_i) + e3 = 0 with
    e1 = -2 l2 rho_yi, e2 = -2 l2 rho_xi, e3 = rho_xi^2 + rho_yi^2 + l2^2 - l3^2 (m^2 each).

    ``rho_i`` has shape (..., 2) (or (..., 3, 2)); the results have its shape without the last axis.
    """
    rx, ry = rho_i[..., 0], rho_i[..., 1]
    e1 = -2.0 * robot.l2 * ry
    e2 = -2.0 * robot.l2 * rx
    e3 = rx**2 + ry**2 + robot.l2**2 - robot.l3**2
    return e1, e2, e3


def ik_discriminant(e1: np.ndarray, e2: np.ndarray, e3: np.ndarray) -> np.ndarray:
    """D = e1^2 + e2^2 - e3^2 (m^4) of eq. 4 for the :func:`ik_coefficients`: the chain closes iff D >= 0."""
    return e1**2 + e2**2 - e3**2


def theta_eq4(e1: np.ndarray, e2: np.ndarray, e3: np.ndarray, disc: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Eq. 4 with atan2: theta = 2 atan2(-e1 + s sqrt(D), e3 - e2) (rad), wrapped; D >= 0 unchecked."""
    return wrap_angle(2.0 * np.arctan2(-e1 + s * np.sqrt(disc), e3 - e2))


def beta_eq5(robot: RobotDescription, rho_i: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Eq. 5 with atan2: beta = atan2(rho_y - l2 sin theta, rho_x - l2 cos theta) (rad), wrapped."""
    return wrap_angle(np.arctan2(rho_i[..., 1] - robot.l2 * np.sin(theta), rho_i[..., 0] - robot.l2 * np.cos(theta)))


def elbow_cosine(robot: RobotDescription, rho_i: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The elbow angle of each chain by the law of cosines, for ``rho_i`` (..., 3, 2) the vectors
    A_i C_i (m, :func:`rho`): c = cos(beta_i - theta_i) = (|rho_i|^2 - l2^2 - l3^2) / (2 l2 l3),
    u = 1 - c^2 = sin^2(beta_i - theta_i) (negative beyond the reach limit, smooth through it) and
    du / dzeta_i at a fixed pose (1/m), from dc / dzeta_i = -(rho_i . e(gamma_i)) / (l2 l3).

    >>> from pkm_sim import load_robot
    >>> r = load_robot("3rrr")  # a leg stretched straight: |rho| = l2 + l3, c = 1, u = 0
    >>> c, u, _ = elbow_cosine(r, np.array([[r.l2 + r.l3, 0.0]] * 3))
    >>> np.round(c, 12).tolist(), np.round(u, 12).tolist()
    ([1.0, 1.0, 1.0], [0.0, 0.0, 0.0])
    """
    l2, l3 = robot.l2, robot.l3
    rx, ry = rho_i[..., 0], rho_i[..., 1]
    c = (rx * rx + ry * ry - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)
    dc = -(rx * np.cos(robot.gamma) + ry * np.sin(robot.gamma)) / (l2 * l3)
    return c, 1.0 - c * c, -2.0 * c * dc


def beta_rate_by_zeta(robot: RobotDescription, theta: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """d beta_i / d zeta_i at a held pose (1/m): cos(gamma_i - theta_i) / (l3 sin(beta_i - theta_i)),
    infinite (or NaN) at the reach limit, without a warning; ``theta``, ``beta`` (..., 3) rad."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.cos(robot.gamma - theta) / (robot.l3 * np.sin(beta - theta))


def inverse_kinematics(
    robot: RobotDescription, pose, zeta, branches: Sequence[int] | None = None, *, check_stroke: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1-5: actuated angles theta (3,) and passive angles beta (3,), rad, wrapped to (-pi, pi].

    Parameters: ``pose`` = [x, y, alpha] (m, m, rad); ``zeta`` (3,) slider
    positions in m; ``branches`` the sign s_i = +1/-1 in front of the square root
    of eq. 4 per chain (working mode), ``None`` for ``robot.default_branches``.

    Raises :class:`~pkm_sim.errors.UnreachablePoseError` (naming the chain,
    1-based, the pose and the discriminant) when ``D = e1^2 + e2^2 - e3^2 < 0``.

    Example: the symmetric 3RRR at the base centre.  Every elbow B_i lies at l3 = 0.232 m
    from its platform point C_i, and by the threefold symmetry consecutive theta differ by
    2 pi / 3 (mod 2 pi):

    >>> from pkm_sim import load_robot
    >>> from pkm_sim.kinematics import chain_points
    >>> r = load_robot("3rrr")
    >>> theta, beta = inverse_kinematics(r, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    >>> A, B, C = chain_points(r, [0.0, 0.0, 0.0], theta, beta, [0.0, 0.0, 0.0])
    >>> np.round(np.hypot(*(C - B).T), 12).tolist()
    [0.232, 0.232, 0.232]
    >>> np.round(wrap_angle(theta[1:] - theta[:-1]) / (2 * np.pi / 3), 12).tolist()
    [-1.0, -1.0]
    """
    X = _vector(pose, "pose")
    z = _zeta(robot, zeta, check_stroke)
    s = _branches(robot, branches)
    r = _rho(robot, X, z)
    e1, e2, e3 = ik_coefficients(robot, r)
    disc = ik_discriminant(e1, e2, e3)
    for i in range(3):
        if disc[i] < 0.0:
            reach = float(np.hypot(*r[i]))
            raise UnreachablePoseError(
                f"pose [x, y, alpha] = {X.tolist()!r} (m, m, rad) with zeta = {z.tolist()!r} m is unreachable "
                f"for chain {i + 1}: discriminant e1^2 + e2^2 - e3^2 = {float(disc[i])!r} m^4 < 0 "
                f"(|A_{i + 1}C_{i + 1}| = {reach!r} m; reachable: "
                f"[{abs(robot.l2 - robot.l3)!r}, {robot.l2 + robot.l3!r}] m)"
            )
    theta = theta_eq4(e1, e2, e3, disc, s)
    return theta, beta_eq5(robot, r, theta)


class ScalarChains:
    """Scalar twin of :func:`rho`, :func:`ik_coefficients`, :func:`theta_eq4`, :func:`beta_eq5` and
    :func:`normalized_A_rows` for one chain at a time, in plain floats, and (all chains at once) of
    :func:`jacobian_singular_values` with :func:`type1_indicator`.

    For per-step loops (the gradient flow's analytic gradient) where numpy's per-call
    overhead would dominate; the same formulas in the same order, pinned to the
    vectorised functions by ``tests/model/test_formulas.py::test_scalar_chains_twin``.
    ``branches`` the signs s_i of eq. 4.
    """

    def __init__(self, robot: RobotDescription, branches: Sequence[int]) -> None:
        self.l2, self.l3, self.h = robot.l2, robot.l3, robot.h
        self.g = [float(v) for v in robot.gamma]
        self.cg = [math.cos(v) for v in self.g]
        self.sg = [math.sin(v) for v in self.g]
        self.ax = [robot.a * math.cos(v + _HALF_PI) for v in self.g]
        self.ay = [robot.a * math.sin(v + _HALF_PI) for v in self.g]
        self.s = [float(v) for v in branches]
        self.active = [1.0 if a else 0.0 for a in robot.prismatic_active]  # zeta columns of J that move

    def rho(self, i: int, x: float, y: float, alpha: float, zeta_i: float) -> tuple[float, float]:
        """Eq. 2: (rho_xi, rho_yi) (m) of chain i (0-based) at pose (x, y, alpha) (m, m, rad), slider zeta_i (m)."""
        gi, h = self.g[i], self.h
        return (x + h * math.cos(alpha + gi + _HALF_PI) - self.ax[i] - zeta_i * self.cg[i],
                y + h * math.sin(alpha + gi + _HALF_PI) - self.ay[i] - zeta_i * self.sg[i])

    def ik(self, i: int, rx: float, ry: float) -> tuple[float, float, float]:
        """Eq. 3-5 for chain i: (D, theta_i, beta_i) (m^4, rad, rad); theta and beta are NaN where D < 0."""
        l2, l3 = self.l2, self.l3
        e1, e2, e3 = -2.0 * l2 * ry, -2.0 * l2 * rx, rx * rx + ry * ry + l2 * l2 - l3 * l3
        disc = e1 * e1 + e2 * e2 - e3 * e3
        if disc < 0.0:
            return disc, math.nan, math.nan
        th = wrap_angle(2.0 * math.atan2(-e1 + self.s[i] * math.sqrt(disc), e3 - e2))
        be = wrap_angle(math.atan2(ry - l2 * math.sin(th), rx - l2 * math.cos(th)))
        return disc, th, be

    def a_row(self, i: int, alpha: float, beta_i: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Row i of :func:`normalized_A_rows` and its beta_i-derivative (:func:`normalized_A_rows_dbeta`)."""
        psi = beta_i - self.g[i] - alpha - _HALF_PI
        cb, sb = math.cos(beta_i), math.sin(beta_i)
        return (cb, sb, math.sin(psi)), (-sb, cb, math.cos(psi))

    def singular_values_and_type1(self, alpha: float, theta: Sequence[float],
                                  beta: Sequence[float]) -> tuple[np.ndarray, float]:
        """Scalar twin of ``jacobian_singular_values(jacobian(...), robot)`` (J = A^-1 B of eq. 7-8 over
        the moving actuators, descending) and :func:`type1_indicator`, at the platform angle ``alpha``
        and the chain angles ``theta``, ``beta`` (rad); the singular values are empty if A is singular.

        B is diagonal per chain (b_ii on theta_i, b_i,i+3 on zeta_i), so J J^T = A^-1 D A^-T with
        D = diag(b_ii^2 + [active_i] b_i,i+3^2): a 3x3 symmetric eigenproblem instead of an SVD
        of the 3x6 J, a few microseconds (the simulator node, per published kinematic state).
        Pinned to the readable pair by ``tests/model/test_formulas.py::test_scalar_singular_values_twin``.
        """
        l2, l3 = self.l2, self.l3
        l3h = l3 * self.h
        rows, d, t1 = [], [], math.inf
        for i, (th, b) in enumerate(zip(theta, beta)):
            (cos_b, sin_b, sin_psi), _ = self.a_row(i, alpha, b)
            rows.append((l3 * cos_b, l3 * sin_b, l3h * sin_psi))  # row i of A (eq. 7)
            sb = math.sin(b - th)
            cbg = self.active[i] * math.cos(b - self.g[i])
            t1 = min(t1, math.sqrt(sb * sb + cbg * cbg))  # chain i's normalised row of B (type1_indicator)
            d.append((l2 * l3 * sb) ** 2 + (l3 * cbg) ** 2)
        m = _a_inv_d_a_inv_t(rows, d)
        if m is None:
            return np.zeros(0), t1
        if not all(map(math.isfinite, m)):  # (a finite symmetric matrix has finite eigenvalues)
            return np.zeros(0), t1
        m00, m01, m02, m11, m12, m22 = m
        ev = np.linalg.eigvalsh(np.array(((m00, m01, m02), (m01, m11, m12), (m02, m12, m22)))).tolist()
        # plain floats: for a 3-vector, numpy's per-call dispatch costs more than the arithmetic
        return np.array([math.sqrt(e) if e > 0.0 else 0.0 for e in reversed(ev)]), t1


def _a_inv_d_a_inv_t(A: Sequence[Sequence[float]], d: Sequence[float]) -> tuple[float, ...] | None:
    """M = A^-1 diag(d) A^-T for a 3x3 A (rows), as (m00, m01, m02, m11, m12, m22); None if singular."""
    (a, b, c), (e, f, g), (h, i, j) = A
    c00, c01, c02 = f * j - g * i, c * i - b * j, b * g - c * f  # adjugate rows
    c10, c11, c12 = g * h - e * j, a * j - c * h, c * e - a * g
    c20, c21, c22 = e * i - f * h, b * h - a * i, a * f - b * e
    det = a * c00 + b * c10 + c * c20
    if det == 0.0 or not math.isfinite(det):
        return None
    r = 1.0 / det
    inv = ((c00 * r, c01 * r, c02 * r), (c10 * r, c11 * r, c12 * r), (c20 * r, c21 * r, c22 * r))
    d0, d1, d2 = d

    def m(p: int, q: int) -> float:
        x, y = inv[p], inv[q]
        return x[0] * d0 * y[0] + x[1] * d1 * y[1] + x[2] * d2 * y[2]
    return m(0, 0), m(0, 1), m(0, 2), m(1, 1), m(1, 2), m(2, 2)
