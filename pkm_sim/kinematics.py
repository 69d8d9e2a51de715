"""Kinematic model of the planar (P)RRR parallel manipulators (paper eq. 1-8).

ROS-free; SI units (m) and radians everywhere; numpy float arrays.

Conventions (``docs/architecture.md``, ``docs/model.md``), with
``e(phi) = [cos phi, sin phi]`` and chains ``i = 1, 2, 3`` (0-based in arrays)::

    A_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i)           slider carriage (rotary actuator)
    B_i = A_i + l2 e(theta_i)                                elbow
    C_i = B_i + l3 e(beta_i) = [x, y] + h e(alpha + gamma_i + pi/2)   platform joint

``theta_i`` and ``beta_i`` are absolute angles, returned wrapped to (-pi, pi].
Pose ``X = [x, y, alpha]`` (m, m, rad); actuators (eq. 8)
``Theta = [theta_1 theta_2 theta_3 zeta_1 zeta_2 zeta_3]`` (rad, rad, rad, m, m, m).

Paper misprints fixed here (docs/model.md, items 1-4):

* eq. 4 is evaluated with ``atan2`` (``theta = 2 atan2(-e1 + s sqrt(D), e3 - e2)``);
  a negative discriminant ``D`` raises :class:`~pkm_sim.errors.UnreachablePoseError`;
* eq. 5 is evaluated with ``atan2``;
* eq. 6 misses ``alpha``: the platform point is ``[x, y] + h e(alpha + gamma_i + pi/2)``;
* eq. 7: ``a_i3 = l3 h sin(beta_i - gamma_i - alpha - pi/2)`` (minus, not the printed plus).

Slider positions ``zeta``: every function that takes ``zeta`` checks it against
the robot's stroke when ``check_stroke=True`` (the default): an active chain
needs ``zeta_i`` in ``[-stroke/2, +stroke/2]`` and a locked chain needs
``zeta_i = 0``, both up to :data:`STROKE_TOL`; otherwise a ``ValueError`` names
the chain, the value and the valid range.  Pass ``check_stroke=False`` to
evaluate the bare geometry (e.g. a 3RRR model with the sliders moved).

Singularity measures (docs/model.md, item 9): ``det_A_normalized = det(A)/(l3^3 h)``
(signed, unit-free, equal to the determinant of A with its rows divided by l3
and its alpha column divided by h); the type-II margin is ``|det_A_normalized|``
(default) or the smallest singular value of that normalised A.  The type-I indicator is
the rank measure of B (eq. 7): chain i's row of B normalised (theta column / (l2 l3), zeta column
/ l3) is ``[sin(beta_i - theta_i), cos(beta_i - gamma_i)]`` with an active slider and
``[sin(beta_i - theta_i)]`` for a locked chain, and the indicator is the smallest row norm: zero
exactly where a row of B vanishes (B loses rank).  The leg reach measure
``min_i |sin(beta_i - theta_i)|`` (:func:`leg_reach_indicator`) is zero where a leg is stretched
or folded, the reach limit of IK for the given sliders; for a chain without an active slider the
two coincide.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from .errors import ConvergenceError, SingularConfigurationError, UnreachablePoseError
from .robot import RobotDescription

__all__ = [
    "STROKE_TOL", "TYPE1_THRESHOLD", "TYPE2_THRESHOLD",
    "wrap_angle", "base_points", "platform_points", "rho", "ik_coefficients", "theta_eq4", "beta_eq5",
    "ik_discriminant", "elbow_cosine", "beta_rate_by_zeta", "ScalarChains", "normalized_A_rows", "normalized_A_rows_dbeta",
    "inverse_kinematics", "loop_residuals", "forward_kinematics", "assembly_modes",
    "chain_points", "jacobian_matrices", "jacobian_matrices_batch", "jacobian", "jacobian_singular_values",
    "det_A_normalized", "normalized_A", "sigma_min_normalized", "type2_margin", "type1_indicator", "leg_reach_indicator",
    "classify",
    "SingularityReport", "singularity_report", "GridEvaluation", "evaluate_grid", "type2_locus",
    "static_deflection", "deflected_margin", "only_assembly_mode_near",
]

#: m, tolerance on the stroke check (slack for numerical drift of a simulated zeta).
STROKE_TOL = 1e-9
#: Default thresholds of :func:`classify` (unit-free).
TYPE2_THRESHOLD = 0.05
TYPE1_THRESHOLD = 0.05

_HALF_PI = 0.5 * math.pi


# --------------------------------------------------------------------------- input checks
def _vector(value, name: str, batch: bool = False) -> np.ndarray:
    """A finite float array of shape (3,) (or (..., 3) if ``batch``), else ValueError naming ``name``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected numbers, got {value!r}") from None
    shape_ok = (arr.ndim >= 1 and arr.shape[-1] == 3) if batch else arr.shape == (3,)
    if not shape_ok:
        want = "(..., 3)" if batch else "(3,)"
        raise ValueError(f"{name}: expected an array of shape {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        first = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{name}: every entry must be finite, got {float(arr[first])!r} at index {first}")
    return arr


def _branches(robot: RobotDescription, branches) -> np.ndarray:
    """Branch signs (3,) of +1/-1; ``None`` means ``robot.default_branches``."""
    if branches is None:
        branches = robot.default_branches
    arr = np.asarray(branches, dtype=float)
    if arr.shape != (3,) or not np.all((arr == 1.0) | (arr == -1.0)):
        raise ValueError(f"branches: expected three signs, each +1 or -1 (one per chain), got {branches!r}")
    return arr


def _check_stroke(robot: RobotDescription, zeta: np.ndarray) -> None:
    """Raise ValueError if a slider position is outside its chain's range (see module doc)."""
    limits = robot.zeta_limits
    bad = (zeta < limits[:, 0] - STROKE_TOL) | (zeta > limits[:, 1] + STROKE_TOL)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        i = int(idx[-1])
        value = float(zeta[tuple(idx)])
        lo, hi = (float(v) for v in limits[i])
        kind = "active slider, stroke/2" if robot.prismatic_active[i] else "locked slider"
        raise ValueError(
            f"zeta: chain {i + 1} of robot {robot.name!r} has zeta_{i + 1} = {value!r} m; valid: "
            f"[{lo!r}, {hi!r}] m ({kind}); pass check_stroke=False to evaluate the bare geometry"
        )


def _zeta(robot: RobotDescription, zeta, check_stroke: bool, batch: bool = False) -> np.ndarray:
    z = _vector(zeta, "zeta", batch=batch)
    if check_stroke:
        _check_stroke(robot, z)
    return z


# --------------------------------------------------------------------------- geometry (eq. 2)
def wrap_angle(angle):
    """Angle(s) in rad wrapped to (-pi, pi]."""
    return math.pi - np.mod(math.pi - np.asarray(angle, dtype=float), 2.0 * math.pi)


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
    """C_i = [x, y] + h e(alpha + gamma_i + pi/2) (eq. 6 corrected), m, shape (..., 3, 2).

    ``pose`` is ``[x, y, alpha]`` (m, m, rad), shape (..., 3).
    """
    return _platform_points(robot, _vector(pose, "pose", batch=True))


def _rho(robot: RobotDescription, pose: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    return _platform_points(robot, pose) - _base_points(robot, zeta)


def rho(robot: RobotDescription, pose, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """Eq. 2 ("+pi/2" variant): rho_i = [x, y] + h e(alpha + gamma_i + pi/2) - zeta_i e(gamma_i) - a e(gamma_i + pi/2).

    The vector A_i C_i in m, rows ``[rho_xi, rho_yi]``, shape (..., 3, 2), for
    ``pose`` (..., 3) in (m, m, rad) and ``zeta`` (..., 3) in m.
    """
    return _rho(robot, _vector(pose, "pose", batch=True), _zeta(robot, zeta, check_stroke, batch=True))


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
    """Eq. 4 with atan2 (docs/model.md, item 1): theta = 2 atan2(-e1 + s sqrt(D), e3 - e2) (rad), wrapped.

    Arrays broadcast together (the coefficients of :func:`ik_coefficients`, m^2; D = e1^2 +
    e2^2 - e3^2 >= 0, m^4, unchecked; s the branch signs): the vectorised core of
    :func:`inverse_kinematics` for callers that checked D themselves."""
    return wrap_angle(2.0 * np.arctan2(-e1 + s * np.sqrt(disc), e3 - e2))


def beta_eq5(robot: RobotDescription, rho_i: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Eq. 5 with atan2: beta = atan2(rho_y - l2 sin theta, rho_x - l2 cos theta) (rad), in (-pi, pi].

    ``rho_i`` (..., 2) the vectors A_i C_i (m, :func:`rho`), ``theta`` (...) rad; unchecked."""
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
    """d beta_i / d zeta_i with the pose held (1/m): cos(gamma_i - theta_i) / (l3 sin(beta_i - theta_i)),
    from differentiating B_i + l3 e(beta_i) = C_i along e(theta_i); ``theta``, ``beta`` (..., 3) rad.
    Infinite (or NaN) at the reach limit sin(beta_i - theta_i) = 0, without a warning."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.cos(robot.gamma - theta) / (robot.l3 * np.sin(beta - theta))


class ScalarChains:
    """Scalar twin of :func:`rho`, :func:`ik_coefficients`, :func:`theta_eq4`, :func:`beta_eq5` and
    :func:`normalized_A_rows` for one chain at a time, in plain floats, and (all chains at once) of
    :func:`jacobian_singular_values` with :func:`type1_indicator`.

    For per-step loops (the gradient flow's analytic gradient) where numpy's per-call
    overhead would dominate; the same formulas in the same order, pinned to the
    vectorised functions by ``tests/test_formulas.py::test_scalar_chains_twin``.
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
        th = math.pi - (math.pi - 2.0 * math.atan2(-e1 + self.s[i] * math.sqrt(disc), e3 - e2)) % (2.0 * math.pi)
        be = math.pi - (math.pi - math.atan2(ry - l2 * math.sin(th), rx - l2 * math.cos(th))) % (2.0 * math.pi)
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
        Pinned to the readable pair by ``tests/test_formulas.py::test_scalar_singular_values_twin``.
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


# --------------------------------------------------------------------------- inverse kinematics (eq. 1-5)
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


# --------------------------------------------------------------------------- forward kinematics (eq. 6)
def _elbows(robot: RobotDescription, theta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    return _base_points(robot, zeta) + robot.l2 * _e(theta)


def _loop(robot: RobotDescription, pose: np.ndarray, elbows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half squared loop residual g_i = (|C_i - B_i|^2 - l3^2)/2 (m^2) and its Jacobian dg/dX (3, 3).

    dg_i/dX = [d_x, d_y, h d . e(alpha + gamma_i + pi)] with d = C_i - B_i; at a
    solution d = l3 e(beta_i), so the Jacobian is A of eq. 7.
    """
    d = _platform_points(robot, pose) - elbows
    g = 0.5 * (np.sum(d**2, axis=-1) - robot.l3**2)
    de = robot.h * _e(pose[2] + robot.gamma + math.pi)  # d/dalpha of h e(alpha + gamma + pi/2)
    jac = np.column_stack([d[:, 0], d[:, 1], np.sum(d * de, axis=-1)])
    return g, jac


def loop_residuals(robot: RobotDescription, pose, theta, zeta, *, check_stroke: bool = True) -> np.ndarray:
    """Eq. 6 (corrected): |C_i - B_i| - l3 per chain, m, shape (3,); zero when the loops close."""
    X = _vector(pose, "pose")
    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    d = _platform_points(robot, X) - _elbows(robot, th, z)
    return np.hypot(d[:, 0], d[:, 1]) - robot.l3


def forward_kinematics(
    robot: RobotDescription,
    theta,
    zeta,
    guess,
    *,
    tol: float = 1e-12,
    max_iter: int = 50,
    check_stroke: bool = True,
) -> np.ndarray:
    """Eq. 6 (with the missing alpha restored): the pose [x, y, alpha] (m, m, rad) for theta (3,) rad and zeta (3,) m.

    Newton's method from ``guess`` (m, m, rad) on g_i = (|C_i - B_i|^2 - l3^2)/2
    with the analytic Jacobian (A of eq. 7 at the solution) and step halving
    when a step does not reduce |g|.  Converged when max_i ||C_i - B_i| - l3| <= ``tol`` (m).
    The solution is the assembly mode Newton reaches from the guess (see
    :func:`assembly_modes` for all of them).  alpha is not wrapped: it stays on
    the 2 pi branch of the guess.

    Raises :class:`~pkm_sim.errors.ConvergenceError` after ``max_iter`` iterations,
    when no step along the Newton direction reduces |g| (a local minimum that is
    not a solution), or if the Jacobian becomes singular.
    """
    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    X = _vector(guess, "guess").copy()
    if not (tol > 0.0 and math.isfinite(tol)):
        raise ValueError(f"tol: expected a finite number > 0 (m), got {tol!r}")
    elbows = _elbows(robot, th, z)
    g, jac = _loop(robot, X, elbows)
    reason = f"{max_iter} Newton iterations"
    for _ in range(max_iter + 1):
        err = float(np.max(np.abs(np.sqrt(np.maximum(2.0 * g + robot.l3**2, 0.0)) - robot.l3)))
        if err <= tol:
            return X
        try:
            step = np.linalg.solve(jac, g)
        except np.linalg.LinAlgError:
            reason = "a singular Jacobian"
            break
        # step halving keeps Newton from leaping to a far assembly mode
        lam, norm0 = 1.0, float(np.linalg.norm(g))
        g_new, jac_new = _loop(robot, X - step, elbows)
        while np.linalg.norm(g_new) >= norm0 and lam >= 1e-6:
            lam *= 0.5
            g_new, jac_new = _loop(robot, X - lam * step, elbows)
        if lam < 1e-6:
            reason = "a local minimum of the residual that is not a solution"
            break
        X, g, jac = X - lam * step, g_new, jac_new
    raise ConvergenceError(
        f"forward kinematics did not converge (stopped by {reason}): loop residual {err!r} m > tol {tol!r} m "
        f"at {X.tolist()!r} (theta = {th.tolist()!r} rad, zeta = {z.tolist()!r} m, guess = "
        f"{np.asarray(guess).tolist()!r}); the actuators may admit no assembly, or the guess is too far"
    )


def _two_circle_positions(robot: RobotDescription, alpha: np.ndarray, elbows: np.ndarray):
    """Platform centre for orientation(s) ``alpha`` closing chains 1 and 2.

    |C_i - B_i| = l3 puts [x, y] on a circle of radius l3 around P_i = B_i - h e(alpha + gamma_i + pi/2).
    Returns the two intersections X_+, X_- (..., 2) of the circles of chains 1
    and 2 and the value k^2 = l3^2 - |P_2 - P_1|^2 / 4 (they exist where k^2 >= 0).
    """
    p = elbows - robot.h * _e(alpha[..., None] + robot.gamma + _HALF_PI)  # (..., 3, 2)
    mid = 0.5 * (p[..., 0, :] + p[..., 1, :])
    u = p[..., 1, :] - p[..., 0, :]
    dist = np.hypot(u[..., 0], u[..., 1])
    k2 = robot.l3**2 - 0.25 * dist**2
    k = np.sqrt(np.maximum(k2, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        n = np.stack([-u[..., 1], u[..., 0]], axis=-1) / dist[..., None]
    return mid + k[..., None] * n, mid - k[..., None] * n, k2, p


def _chain3_residual(robot: RobotDescription, alpha, elbows: np.ndarray, sign: float):
    """g_3 (m^2) on circle-intersection branch ``sign`` (+1/-1) of chains 1-2 at ``alpha`` (rad)."""
    xp, xm, k2, p = _two_circle_positions(robot, np.asarray(alpha, dtype=float), elbows)
    xy = xp if sign > 0 else xm
    d = xy - p[..., 2, :]
    return 0.5 * (np.sum(d**2, axis=-1) - robot.l3**2), k2


def _assembly_brackets(robot: RobotDescription, elbows: np.ndarray, n_alpha: int, alpha_range):
    """The grid cells of :func:`assembly_modes` where chain 3's residual changes sign on a branch of chains
    1-2 ((sign, a0, a1) brackets), the grid, the cells where the circles of chains 1 and 2 stop meeting
    ((sign, j)), the residual on the grid per branch and where the circles meet."""
    if int(n_alpha) < 16:
        raise ValueError(f"n_alpha: expected an integer >= 16, got {n_alpha!r}")
    grid = np.linspace(-math.pi, math.pi, int(n_alpha) + 1)
    if alpha_range is not None:
        lo, hi = (float(v) for v in alpha_range)
        j0 = max(int(np.searchsorted(grid, lo, side="right")) - 1, 0)
        j1 = min(int(np.searchsorted(grid, hi, side="left")), grid.size - 1)
        grid = grid[j0:j1 + 1]
    k2 = _two_circle_positions(robot, grid, elbows)[2]
    ok = k2 >= 0.0  # orientations where the circles of chains 1 and 2 meet
    brackets: list[tuple[float, float, float]] = []
    edges: list[tuple[float, int]] = []
    f_of = {}
    for sign in (1.0, -1.0):
        f = f_of[sign] = _chain3_residual(robot, grid, elbows, sign)[0]
        both = ok[:-1] & ok[1:]
        for j in np.flatnonzero(both & ((f[:-1] == 0.0) | (f[:-1] * f[1:] < 0.0))):
            brackets.append((sign, grid[j], grid[j + 1]))
        edges += [(sign, int(j)) for j in np.flatnonzero(ok[:-1] != ok[1:])]
    return brackets, grid, edges, f_of, ok


def only_assembly_mode_near(robot: RobotDescription, theta, zeta, pose, alpha_range: tuple[float, float], *,
                            n_alpha: int = 3600) -> bool:
    """True if, for the actuators theta (3,) rad and zeta (3,) m, the scan of :func:`assembly_modes`
    over ``alpha_range`` (rad) meets no mode but the one of ``pose`` (m, m, rad; an assembly of those
    actuators): a single sign change, in the cell of the pose's orientation on its branch, and no edge
    of the circles' domain.  False where another mode may lie there (then :func:`assembly_modes` says)."""
    th = _vector(theta, "theta")
    z = _vector(zeta, "zeta")
    X = _vector(pose, "pose")
    elbows = _elbows(robot, th, z)
    brackets, _, edges, _, _ = _assembly_brackets(robot, elbows, n_alpha, alpha_range)
    if edges or len(brackets) != 1:
        return False
    sign, a0, a1 = brackets[0]
    al = float(wrap_angle(X[2]))
    if not a0 <= al <= a1:
        return False
    xp, xm, _, _ = _two_circle_positions(robot, np.array(al), elbows)
    mine = 1.0 if np.hypot(*(xp - X[:2])) <= np.hypot(*(xm - X[:2])) else -1.0
    return mine == sign


def assembly_modes(
    robot: RobotDescription,
    theta,
    zeta,
    *,
    n_alpha: int = 3600,
    tol: float = 1e-12,
    check_stroke: bool = True,
    alpha_range: tuple[float, float] | None = None,
) -> np.ndarray:
    """All assembly modes: every pose (n, 3) (m, m, rad, alpha wrapped) with |C_i - B_i| = l3 for i = 1, 2, 3.

    For fixed actuators theta (3,) rad and zeta (3,) m the elbows B_i are known.
    For each orientation alpha, chains 1 and 2 put [x, y] on two circles whose
    intersections are the two branches X_+(alpha), X_-(alpha); chain 3's residual
    g_3 is then a scalar function of alpha on each branch.  Sign changes on a
    grid of ``n_alpha`` orientations over [-pi, pi], including the ends of the
    intervals where the circles meet, are bracketed and refined with Brent's
    method, then polished by :func:`forward_kinematics` and deduplicated.
    A planar 3-RRR-type mechanism has at most 6 real modes.  Double roots
    (modes exactly on a type-II singularity) may be missed.  Returns shape
    (0, 3) if the actuators admit no assembly; rows sorted by alpha.  ``alpha_range`` (lo, hi) (rad,
    within [-pi, pi]) scans only the cells of that grid which meet [lo, hi]: the same modes there,
    for a fraction of the cost.
    """
    from scipy.optimize import brentq  # imported here: scipy.optimize costs ~0.5 s at start-up

    th = _vector(theta, "theta")
    z = _zeta(robot, zeta, check_stroke)
    elbows = _elbows(robot, th, z)
    brackets, grid, edges, f_of, ok = _assembly_brackets(robot, elbows, n_alpha, alpha_range)
    for sign, j in edges:
        # the circles stop meeting inside this cell: bracket up to the exact edge
        a0, a1 = grid[j], grid[j + 1]
        edge = brentq(lambda al: _two_circle_positions(robot, np.array(al), elbows)[2], a0, a1, xtol=1e-15)
        inside, f_in = (a0, f_of[sign][j]) if ok[j] else (a1, f_of[sign][j + 1])
        f_edge = float(_chain3_residual(robot, edge, elbows, sign)[0])
        if f_in * f_edge <= 0.0:
            brackets.append((sign, min(inside, edge), max(inside, edge)))
    modes: list[np.ndarray] = []
    for sign, a0, a1 in brackets:
        def fa(al: float, sign: float = sign) -> float:
            return float(_chain3_residual(robot, al, elbows, sign)[0])

        try:
            al = a0 if fa(a0) == 0.0 else brentq(fa, a0, a1, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        except ValueError:  # edge of the circles' domain rounded the wrong way
            continue
        xp, xm, _, _ = _two_circle_positions(robot, np.array(al), elbows)
        guess = np.array([*(xp if sign > 0 else xm), al])
        try:
            X = forward_kinematics(robot, th, z, guess, tol=tol, check_stroke=False)
        except ConvergenceError:
            X = guess  # Newton failed (A nearly singular): keep Brent's root if it closes the loops
        X[2] = float(wrap_angle(X[2]))
        if np.linalg.norm(X[:2] - guess[:2]) > 1e-6 or abs(float(wrap_angle(X[2] - al))) > 1e-6:
            X = guess  # Newton left the bracketed root for another mode: same fallback
        d = _platform_points(robot, X) - elbows
        if np.max(np.abs(np.hypot(d[:, 0], d[:, 1]) - robot.l3)) > 1e-10:
            continue
        if all(np.linalg.norm(X[:2] - m[:2]) > 1e-8 or abs(float(wrap_angle(X[2] - m[2]))) > 1e-8 for m in modes):
            modes.append(X)
    if not modes:
        return np.zeros((0, 3))
    out = np.array(modes)
    return out[np.argsort(out[:, 2])]


# --------------------------------------------------------------------------- points for drawing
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


# --------------------------------------------------------------------------- velocity (eq. 7-8)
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


# --------------------------------------------------------------------------- singularity measures
def normalized_A(A: np.ndarray, robot: RobotDescription) -> np.ndarray:
    """A with its rows divided by l3 and its alpha column divided by h (unit-free), shape (..., 3, 3)."""
    return np.asarray(A, dtype=float) / robot.l3 * np.array([1.0, 1.0, 1.0 / robot.h])


def sigma_min_normalized(An: np.ndarray) -> np.ndarray:
    """Smallest singular value of a unit-free A (..., 3, 3) (:func:`normalized_A`, or the rows of
    :func:`normalized_A_rows`): the ``"sigma"`` type-II margin, 0 at a type-II singularity."""
    return np.linalg.svd(An, compute_uv=False)[..., -1]


def det_A_normalized(A: np.ndarray, robot: RobotDescription) -> np.ndarray | float:
    """det(A) / (l3^3 h): signed, unit-free; zero at a type-II singularity.  ``A`` (..., 3, 3) from eq. 7."""
    d = np.linalg.det(np.asarray(A, dtype=float)) / robot.det_scale
    return float(d) if np.ndim(d) == 0 else d


def type2_margin(A: np.ndarray, robot: RobotDescription, measure: str = "det") -> np.ndarray | float:
    """Unit-free, smooth distance to a type-II singularity (docs/model.md, item 9), >= 0, zero on it.

    ``measure="det"`` (default): |det(A)| / (l3^3 h) (smooth everywhere, the
    usual choice for a gradient flow).  ``measure="sigma"``: smallest singular
    value of :func:`normalized_A` (bounded by 1-ish, but not smooth where
    singular values cross).  ``A`` is (..., 3, 3).

    Example: with the three legs B_i C_i parallel (all beta_i = 0.7 rad) the first two
    columns of A, l3 [cos beta_i, sin beta_i], are proportional, so det A = 0: a type-II
    singularity, whatever theta:

    >>> from pkm_sim import load_robot
    >>> r = load_robot("3rrr")
    >>> A, _ = jacobian_matrices(r, [0.05, 0.01, 0.3], [0.4, 2.0, -1.8], [0.7, 0.7, 0.7], [0.0, 0.0, 0.0])
    >>> round(type2_margin(A, r), 12), round(type2_margin(A, r, "sigma"), 12)
    (0.0, 0.0)
    """
    if measure == "det":
        return abs(det_A_normalized(A, robot)) if np.ndim(A) == 2 else np.abs(det_A_normalized(A, robot))
    if measure == "sigma":
        s = sigma_min_normalized(normalized_A(A, robot))
        return float(s) if np.ndim(s) == 0 else s
    raise ValueError(f"measure: expected 'det' or 'sigma', got {measure!r}")


def leg_reach_indicator(theta, beta) -> np.ndarray | float:
    """The leg reach measure min_i |sin(beta_i - theta_i)| = min_i |b_ii| / (l2 l3): zero when a leg is
    stretched or folded (the reach limit of IK at the given sliders, where the chain's joint rates
    for a planned motion are undefined).  theta, beta (..., 3) in rad.  For a chain with an active
    slider this is not a type-I singularity (see :func:`type1_indicator`)."""
    v = np.min(np.abs(np.sin(np.asarray(beta, dtype=float) - np.asarray(theta, dtype=float))), axis=-1)
    return float(v) if np.ndim(v) == 0 else v


def type1_indicator(robot: RobotDescription, theta, beta) -> np.ndarray | float:
    """The type-I indicator from the rank of B (eq. 7), unit-free: min over the chains of the norm of
    chain i's row of B normalised (theta column / (l2 l3), zeta column / l3):
    ``hypot(sin(beta_i - theta_i), cos(beta_i - gamma_i))`` with an active slider (its row
    [b_ii, b_i,i+3] loses rank only if both vanish), ``|sin(beta_i - theta_i)|`` for a locked chain
    (the leg reach measure, :func:`leg_reach_indicator`).  Zero exactly where B loses rank, the
    type-I singularity.  theta, beta (..., 3) in rad.

    >>> from pkm_sim import load_robot
    >>> th, be = np.zeros(3), np.zeros(3)  # every leg stretched: sin(beta - theta) = 0
    >>> type1_indicator(load_robot("3rrr"), th, be)
    0.0
    >>> round(type1_indicator(load_robot("3prrr"), th, be), 12)  # the sliders still move C_i: |cos gamma_i|
    0.5
    """
    th = np.asarray(theta, dtype=float)
    be = np.asarray(beta, dtype=float)
    sbt = np.sin(be - th)
    active = np.asarray(robot.prismatic_active, dtype=bool)
    row = np.where(active, np.hypot(sbt, np.cos(be - robot.gamma)), np.abs(sbt))
    v = np.min(row, axis=-1)
    return float(v) if np.ndim(v) == 0 else v


def classify(
    type2: float,
    type1: float,
    *,
    type2_threshold: float = TYPE2_THRESHOLD,
    type1_threshold: float = TYPE1_THRESHOLD,
) -> str:
    """"near_type_2" if the type-II margin ``type2`` < ``type2_threshold`` (checked first: loss of
    rigidity is the worse case), else "near_type_1" if the type-I indicator ``type1`` <
    ``type1_threshold``, else "regular".  All quantities unit-free (defaults 0.05, 0.05)."""
    for name, v in (("type2", type2), ("type1", type1), ("type2_threshold", type2_threshold),
                    ("type1_threshold", type1_threshold)):
        if not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
    if type2 < type2_threshold:
        return "near_type_2"
    if type1 < type1_threshold:
        return "near_type_1"
    return "regular"


@dataclass(frozen=True)
class SingularityReport:
    """Kinematic state and singularity measures at one pose (SI, rad)."""

    pose: np.ndarray  #: (3,) m, m, rad
    zeta: np.ndarray  #: (3,) m
    branches: tuple[int, int, int]
    theta: np.ndarray  #: (3,) rad
    beta: np.ndarray  #: (3,) rad
    A: np.ndarray  #: (3, 3) eq. 7
    B: np.ndarray  #: (3, 6) eq. 7
    J: np.ndarray | None  #: (3, 6) A^-1 B; None if A is exactly singular
    det_A: float  #: raw det(A), m^4 (per rad), the units of l3^3 h
    det_A_normalized: float  #: det(A) / (l3^3 h), signed, unit-free
    type2_margin: float  #: unit-free, see type2_measure
    type2_measure: str  #: "det" or "sigma"
    type1_indicator: float  #: the rank measure of B (:func:`type1_indicator`)
    sigma_J: np.ndarray  #: singular values of J over the moving actuators (inf if A singular)
    classification: str  #: "regular", "near_type_1" or "near_type_2"


def singularity_report(
    robot: RobotDescription,
    pose,
    zeta,
    branches: Sequence[int] | None = None,
    *,
    measure: str = "det",
    type2_threshold: float = TYPE2_THRESHOLD,
    type1_threshold: float = TYPE1_THRESHOLD,
    check_stroke: bool = True,
) -> SingularityReport:
    """IK at ``pose`` (m, m, rad) for ``zeta`` (m) and ``branches``, then every singularity measure."""
    theta, beta = inverse_kinematics(robot, pose, zeta, branches, check_stroke=check_stroke)
    X = _vector(pose, "pose")
    z = _vector(zeta, "zeta")
    A, B = jacobian_matrices_batch(robot, X, theta, beta)
    try:
        J = np.linalg.solve(A, B)
        sigma = jacobian_singular_values(J, robot)
    except np.linalg.LinAlgError:
        J, sigma = None, np.full(3, np.inf)
    m2 = type2_margin(A, robot, measure)
    m1 = type1_indicator(robot, theta, beta)
    return SingularityReport(
        pose=X, zeta=z, branches=tuple(int(s) for s in _branches(robot, branches)), theta=theta, beta=beta,
        A=A, B=B, J=J, det_A=float(np.linalg.det(A)), det_A_normalized=det_A_normalized(A, robot),
        type2_margin=m2, type2_measure=measure, type1_indicator=m1, sigma_J=sigma,
        classification=classify(m2, m1, type2_threshold=type2_threshold, type1_threshold=type1_threshold),
    )


# --------------------------------------------------------------------------- grids
class GridEvaluation(NamedTuple):
    """Result of :func:`evaluate_grid` for N poses; NaN exactly where ``reachable`` is False."""

    reachable: np.ndarray  #: (N,) bool, every chain's discriminant >= 0
    det_A_normalized: np.ndarray  #: (N,) det(A) / (l3^3 h)
    type2_margin: np.ndarray  #: (N,)
    type1_indicator: np.ndarray  #: (N,) the rank measure of B (:func:`type1_indicator`)
    leg_reach: np.ndarray  #: (N,) min |sin(beta_i - theta_i)| (:func:`leg_reach_indicator`)
    theta: np.ndarray  #: (N, 3) rad
    beta: np.ndarray  #: (N, 3) rad
    discriminant: np.ndarray  #: (N, 3) m^4, e1^2 + e2^2 - e3^2 of eq. 4 (never NaN)


def evaluate_grid(
    robot: RobotDescription,
    poses,
    zeta,
    branches: Sequence[int] | None = None,
    *,
    measure: str = "det",
    check_stroke: bool = True,
) -> GridEvaluation:
    """Vectorised IK and singularity measures over N poses (N, 3) (m, m, rad).

    ``zeta`` is (3,) (the same for every pose) or (N, 3), m.  Unreachable poses
    (any chain with a negative discriminant) are marked in ``reachable`` and get
    NaN in every other field except ``discriminant``; no error is raised for them.
    """
    P = _vector(poses, "poses", batch=True)
    if P.ndim != 2:
        raise ValueError(f"poses: expected shape (N, 3), got {P.shape}")
    z = _zeta(robot, zeta, check_stroke, batch=True)
    if z.shape not in ((3,), P.shape):
        raise ValueError(f"zeta: expected shape (3,) or {P.shape} to match poses, got {z.shape}")
    z = np.broadcast_to(z, P.shape)
    s = _branches(robot, branches)
    if measure not in ("det", "sigma"):
        raise ValueError(f"measure: expected 'det' or 'sigma', got {measure!r}")
    r = _rho(robot, P, z)
    e1, e2, e3 = ik_coefficients(robot, r)
    disc = ik_discriminant(e1, e2, e3)
    ok = np.all(disc >= 0.0, axis=-1)
    n = P.shape[0]
    theta = np.full((n, 3), np.nan)
    beta = np.full((n, 3), np.nan)
    det_n = np.full(n, np.nan)
    margin = np.full(n, np.nan)
    t1 = np.full(n, np.nan)
    reach = np.full(n, np.nan)
    if np.any(ok):
        th = theta_eq4(e1[ok], e2[ok], e3[ok], disc[ok], s)
        be = beta_eq5(robot, r[ok], th)
        A, _ = jacobian_matrices_batch(robot, P[ok], th, be)
        theta[ok], beta[ok] = th, be
        det_n[ok] = np.linalg.det(A) / robot.det_scale
        margin[ok] = np.abs(det_n[ok]) if measure == "det" else sigma_min_normalized(normalized_A(A, robot))
        t1[ok] = type1_indicator(robot, th, be)
        reach[ok] = leg_reach_indicator(th, be)
    return GridEvaluation(ok, det_n, margin, t1, reach, theta, beta, disc)


def type2_locus(
    robot: RobotDescription,
    x,
    y,
    alpha: float,
    zeta,
    branches: Sequence[int] | None = None,
    *,
    check_stroke: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """det(A)/(l3^3 h) on the (x, y) grid (m) at fixed alpha (rad) and zeta (3,) m, for contour plots.

    Returns meshgrids ``X, Y`` and ``D`` of shape (len(y), len(x)); the type-II
    singularity locus is the zero contour of ``D``; NaN where unreachable.
    """
    xs = np.asarray(x, dtype=float).ravel()
    ys = np.asarray(y, dtype=float).ravel()
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys)) and math.isfinite(float(alpha))):
        raise ValueError(f"x, y, alpha: expected finite values, got x={x!r}, y={y!r}, alpha={alpha!r}")
    X, Y = np.meshgrid(xs, ys)
    poses = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, float(alpha))])
    res = evaluate_grid(robot, poses, zeta, branches, check_stroke=check_stroke)
    return X, Y, res.det_A_normalized.reshape(X.shape)


# --------------------------------------------------------------------------- compliance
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


def deflected_margin(robot: RobotDescription, pose, zeta, branches: Sequence[int] | None, stiffness: Sequence[float],
                     wrench: Sequence[float]) -> float:
    """How much of the type-II margin is left where the wrench pushes the platform: the smallest
    sign(det A(X)) det(A) / (l3^3 h) of the two statically deflected states (pose + s dX, zeta + s dzeta),
    s = +1 and -1 (the wrench either way), of :func:`static_deflection`; negative where the deflection
    crosses det A = 0, -1 where a deflected state is out of reach.  ``pose`` (m, m, rad), ``zeta`` (m)."""
    X = _vector(pose, "pose")
    z = _vector(zeta, "zeta")
    theta, beta = inverse_kinematics(robot, X, z, branches, check_stroke=False)
    A, _ = jacobian_matrices_batch(robot, X, theta, beta)
    sign = 1.0 if np.linalg.det(A) >= 0.0 else -1.0
    dX, d_theta = static_deflection(robot, X, theta, beta, stiffness, wrench)
    out = math.inf
    for s in (1.0, -1.0):
        try:
            th, be = inverse_kinematics(robot, X + s * dX, z + s * d_theta[3:], branches, check_stroke=False)
        except UnreachablePoseError:
            return -1.0
        A2, _ = jacobian_matrices_batch(robot, X + s * dX, th, be)
        out = min(out, sign * float(np.linalg.det(A2)) / robot.det_scale)
    return out
