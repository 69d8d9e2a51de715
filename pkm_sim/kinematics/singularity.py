"""Singularity measures (eq. 7-8): the type-II margin from det A, the type-I indicator from the rows
of B, the leg reach measure, their classification, and their evaluation on grids of poses."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from ..errors import UnreachablePoseError
from ..robot import RobotDescription
from .geometry import _rho
from .ik import beta_eq5, ik_coefficients, ik_discriminant, inverse_kinematics, theta_eq4
from .inputs import _branches, _vector, _zeta
from .jacobians import jacobian_matrices_batch, jacobian_singular_values, static_deflection

__all__ = [
    "TYPE2_THRESHOLD", "TYPE1_THRESHOLD", "normalized_A", "sigma_min_normalized", "det_A_normalized",
    "type2_margin", "leg_reach_indicator", "type1_indicator", "classify", "SingularityReport",
    "singularity_report", "GridEvaluation", "evaluate_grid", "type2_locus", "deflected_margin",
]


#: Default thresholds of :func:`classify` (unit-free).
TYPE2_THRESHOLD = 0.05


TYPE1_THRESHOLD = 0.05


def normalized_A(A: np.ndarray, robot: RobotDescription) -> np.ndarray:
    """A with its rows divided by l3 and its alpha column divided by h (unit-free), shape (..., 3, 3)."""
    return np.asarray(A, dtype=float) / robot.l3 * np.array([1.0, 1.0, 1.0 / robot.h])


def sigma_min_normalized(An: np.ndarray) -> np.ndarray:
    """The ``"sigma"`` type-II margin: the smallest singular value of a unit-free A (..., 3, 3)."""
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
    >>> from pkm_sim.kinematics import jacobian_matrices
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
    """min_i |sin(beta_i - theta_i)| (theta, beta (..., 3) rad): zero where a leg is stretched or folded,
    the reach limit of IK at the given sliders (a type-I singularity only for a locked chain)."""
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
