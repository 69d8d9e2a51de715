"""Offline optimisation of the whole slider profile zeta(t) for a given pose path (beyond the paper).

The gradient flow of eq. 22 (:class:`pkm_planner.gradient_flow.GradientFlow`) is local in time:
on the paper's path its maximiser can jump across the stroke during the fast move and drive
the 0.6 kg carriages hard.  This planner knows the whole path in advance and chooses one
smooth profile per active slider that maximises the *minimum* type-II margin along the path,
under bounds on the carriage accelerations and the stroke, away from the legs' reach limits.

Profile (per active chain i, per move k of the path, tau = (t - t_k) / T_k in [0, 1])::

    zeta_i(t) = z_i,k + (z_i,k+1 - z_i,k) s(tau) + sum_m c_i,k,m 64 (tau (1 - tau))^3 P_m(2 tau - 1)

with s the rest-to-rest quintic of the path (``trajectory.quintic``), P_m the Legendre
polynomials (m = 0 .. n_bumps - 1) and z_i,k one knot per pose of the path.  Every term has
zero velocity and acceleration at both ends of each move (s' = s'' = 0; the bumps vanish with
their first two derivatives), so the profile is rest-to-rest and C2; during the holds zeta
stays at the knot.  Locked chains stay at 0.

Optimisation (scipy SLSQP, epigraph form of the max-min)::

    maximise   t - w mean_dense (zeta_dd / a_ref)^2                      (w = ``smoothing``)
    subject to m(X(t_j), zeta(t_j)) >= t                   on the sample grid (``sample_dt``)
               sin^2(beta_i - theta_i) >= s1^2, active i  on the sample grid (leg reach, IK)
               |zeta_i| <= stroke/2 - clearance            on the sample grid
               |zeta_dd_i| <= max_acceleration             on the sample grid (carriage forces)
               |zeta_d_i| <= max_velocity                  (if > 0)

where m = |det(A)| / (l3^3 h) (the project's type-II margin, ``kinematics.type2_margin``).
The margin and sin^2 constraints have analytic gradients: with the pose held, chain i's
beta_i depends on zeta_i only, d beta_i / d zeta_i = cos(gamma_i - theta_i) / (l3 sin(beta_i -
theta_i)), and d det / d beta_i replaces row i by its derivative; the stroke and acceleration
constraints are linear in the coefficients.  ``sin^2 = 1 - cos^2`` with ``cos = (|A_iC_i|^2 -
l2^2 - l3^2) / (2 l2 l3)`` is smooth and defined (negative) beyond the reach limit, so an
unreachable sample is a strongly violated constraint with a gradient that points back, not an
exception; its margin is taken as -1.

Starting points (deterministic, no random numbers): the best constant zeta on a grid of
``n_start`` values per active chain (vectorised over the grid and the samples), the profile
through the per-pose best zeta of that grid, and a greedy sequence of plain quintic moves between
grid knots (each end knot the one whose transition keeps the best minimum margin).  The result is the best feasible one of the
refined starts and the starts themselves, so it is never worse than the best constant zeta of
the grid.  Results are cached in memory per (robot, path, branches, options) and, if a cache
folder is given (default: ``$PKM_CACHE_DIR``, else ``<venv>/cache/redundant_pkm`` when running
in a virtual environment, else none), on disk, keyed also by the hash of this package's sources.

A second phase (``relax`` > 0) then minimises mean (zeta_dd / max_acceleration)^2 subject to the
same constraints and a minimum margin of (1 - relax) times the best one: the gentlest profile
that gives up at most that fraction of the margin (2 % by default).

Defaults and why: ``sample_dt`` 5 ms (61 samples on the paper's 0.3 s move; the margin varies
on a 10-50 ms scale), ``dense_dt`` 1 ms, 4 bumps per move and chain, ``max_acceleration``
20 m/s^2 (12 N of inertial force on a 0.6 kg carriage; the quintic of a full-stroke move in
0.3 s needs 16 m/s^2), ``leg_reach_threshold`` 0.2 (legs at least 11.5 deg from stretched or
folded: theta rates stay within 5x of the well-conditioned case; 0.3 costs the 3PRRR a third of
its margin on the paper path, 0.1 lets it reach 2.45 with nearly stretched legs), clearance
0.1 mm.
"""
from .basis import ZetaProfile
from .cache import clear_cache, default_cache_dir
from .options import OptimizationResult, OptimizerOptions
from .strategy import OptimizedProfile, optimize_zeta_profile

__all__ = [
    "OptimizerOptions", "ZetaProfile", "OptimizationResult", "optimize_zeta_profile",
    "OptimizedProfile", "default_cache_dir", "clear_cache",
]
