"""Kinematic model of the planar (P)RRR parallel manipulators (paper eq. 1-8).

Modules: :mod:`.geometry` (eq. 2), :mod:`.ik` (eq. 1-5), :mod:`.fk` (eq. 6), :mod:`.jacobians`
(eq. 7-8), :mod:`.singularity` (the measures of eq. 7-8), :mod:`.inputs` (the checks).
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

from ..errors import ConvergenceError, SingularConfigurationError, UnreachablePoseError
from ..numerics import wrap_angle
from .fk import assembly_modes, forward_kinematics, loop_residuals, only_assembly_mode_near
from .geometry import base_points, chain_points, platform_points, rho
from .ik import (
    ScalarChains, beta_eq5, beta_rate_by_zeta, elbow_cosine, ik_coefficients, ik_discriminant, inverse_kinematics,
    theta_eq4,
)
from .inputs import STROKE_TOL
from .jacobians import (
    jacobian, jacobian_matrices, jacobian_matrices_batch, jacobian_singular_values, normalized_A_rows,
    normalized_A_rows_dbeta, static_deflection,
)
from .singularity import (
    TYPE1_THRESHOLD, TYPE2_THRESHOLD, GridEvaluation, SingularityReport, classify, deflected_margin, det_A_normalized,
    evaluate_grid, leg_reach_indicator, normalized_A, sigma_min_normalized, singularity_report, type1_indicator,
    type2_locus, type2_margin,
)

__all__ = [
    "ConvergenceError", "SingularConfigurationError", "UnreachablePoseError",  # what the functions raise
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
