"""Rigid-body model of the planar (P)RRR manipulators: paper eq. 9-20.

Lagrangian model in the 12 coordinates of eq. 14,

    q = [zeta1 theta1 beta1 | zeta2 theta2 beta2 | zeta3 theta3 beta3 | x y alpha]

(m for zeta, x, y; rad for the angles), with the six loop constraints of
eq. 16 and the equations of motion of eq. 17,

    M(q) qdd + b(q, qd) + G(q)^T lam = tau + Q_ext,      g(q) = 0.

Conventions (``docs/model.md``): e(phi) = [cos phi, sin phi],
A_i = a e(gamma_i + pi/2) + zeta_i e(gamma_i), B_i = A_i + l2 e(theta_i),
C_i = B_i + l3 e(beta_i) = [x, y] + h e(alpha + gamma_i + pi/2); theta_i and
beta_i are absolute angles; chain i owns constraint rows 2i, 2i+1 (0-based).

Locked sliders (RRR chains) enter through ONE mechanism: extra constraint rows
zeta_i = 0 (:func:`lock_matrix`) appended to G (:func:`extended_constraint_jacobian`).
Their multipliers mu are the slider reactions: the lock acts on zeta_i with
the generalized force -mu_i, i.e. the effort an actuator would have to supply
there is -mu_i (the value :func:`inverse_dynamics` returns in the zeta entry of
a locked chain).  Generalized forces: ``tau`` carries the actuator efforts on
the theta and zeta rows; an external wrench [Fx, Fy, Mz] (N, N, N m) acting on
the platform at its centre enters as Q_ext on the (x, y, alpha) rows.

Every public function accepts either a :class:`~pkm_sim.robot.RobotDescription`
or the precomputed :class:`ModelConstants` of :func:`model_constants` (what the
integrators pass, so constant arrays are built once).

This is the readable reference implementation; the compiled backend (:mod:`pkm_sim.compiled`) is
tested against it.  Modules: :mod:`.constants`, :mod:`.inertia` (M, T, b: eq. 10-15, 19),
:mod:`.constraints` (g, G, Gdot qd: eq. 16; the slider locks), :mod:`.derivatives` (for the Newton
matrix of eq. 21), :mod:`.inverse` (eq. 17, 20), :mod:`.states` (a planned motion to (q, qd, qdd)).
"""
from __future__ import annotations

from .constants import N_Q, ModelConstants, RobotLike, as_vector, model_constants
from .constraints import (
    constraint_bias, constraint_jacobian, constraints, extended_constraint_bias, extended_constraint_jacobian,
    extended_constraints, lock_matrix,
)
from .derivatives import bias_jacobians, constraint_force_jacobian, mass_matrix_derivative_product
from .inertia import bias_forces, kinetic_energy, mass_matrix
from .inverse import (
    IllConditionedWarning, InverseDynamicsResult, generalized_force, inverse_dynamics, inverse_dynamics_full,
    passive_multipliers,
)
from .states import complete_state

__all__ = [
    "ModelConstants", "model_constants",
    "mass_matrix", "kinetic_energy", "bias_forces",
    "constraints", "constraint_jacobian", "constraint_bias",
    "lock_matrix", "extended_constraints", "extended_constraint_jacobian", "extended_constraint_bias",
    "mass_matrix_derivative_product", "bias_jacobians", "constraint_force_jacobian",
    "generalized_force", "inverse_dynamics", "inverse_dynamics_full", "InverseDynamicsResult",
    "IllConditionedWarning", "complete_state", "as_vector", "passive_multipliers", "N_Q", "RobotLike",
]
