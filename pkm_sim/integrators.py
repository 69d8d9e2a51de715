"""Forward dynamics of the constrained equations of motion (paper eq. 17-18, 21).

Every method is a subclass of :class:`Integrator` (the contract is in its
docstring) registered by name with :func:`register_integrator`; that is the one
place a method is added.  :data:`INTEGRATORS` lists the names, the default first,
and :func:`make_integrator` builds one by name.  Two formulations:

``"kkt_rk4"`` (default)
    The index-1 form: at every stage the accelerations and multipliers solve the
    KKT system

        [[M, Ge^T], [Ge, 0]] [qdd; lam] = [f - b; -Gedot qd],

    (Ge = [G; L], the loop constraints and the slider locks) and the ODE
    (q, qd) is advanced by the classical fourth-order Runge-Kutta method.  After
    every step q is projected back onto g(q) = 0 (Newton, minimum-norm
    correction in the metric of M) and qd onto Ge qd = 0 (M-orthogonal
    projection, which never adds kinetic energy).  This keeps the constraints
    at round-off (~1e-15 m, ~1e-14 m/s) and is well conditioned at any step.

``"bdf1"``, ``"bdf2"`` (the paper's method)
    The index-3 DAE of eq. 21 discretised by the backward differentiation
    formula of order 1 or 2 with a fixed step.  BDF2 starts from a past point
    given by the backward Taylor expansion of the consistent initial state
    (BDF1 only if no history is available), and at a jump of a held
    (zero-order-hold) force its past point is shifted to the new force, so it
    stays second order under a controller's piecewise-constant efforts (the
    textbook stencil across the jump is first order: ``history_shift=False``).
    Eliminating u by the BDF formula leaves the unknowns (q, lam) of
    one step, solved by Newton with the analytic Jacobian of the step
    equations, safeguarded by a dogleg trust region (the paper used MATLAB's
    trust-region dogleg).  The momentum equations are multiplied by
    (h beta0)^2 and the multipliers are solved for as Lam = (h beta0)^2 lam,
    the usual scaling that keeps the index-3 Newton matrix O(1) as h -> 0.
    The velocity u comes from the BDF formula, so G u = 0 holds only to
    O(h^k): that is a property of the method, reported, not corrected.

An integrator advances an :class:`IntegratorState` by one step ``h`` (s) under a
generalized force ``force(t) -> (12,)`` (tau + Q_ext, eq. 17), evaluated at the
times the method needs (stage times for RK4, t + h for BDF), so a held
(zero-order-hold) effort and a time-dependent feed-forward are treated alike;
``held=True`` tells a multistep method that the force is constant over the
step and may have jumped at its start.
Failures raise :class:`~pkm_sim.ConvergenceError`; the input state is never
modified (states are immutable).
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Callable, TypeVar

import numpy as np

from . import dynamics as dy
from .errors import ConvergenceError

__all__ = [
    "INTEGRATORS", "METHODS", "Integrator", "IntegratorState", "KKTRungeKutta4", "BDFIndex3", "BDF1", "BDF2",
    "register_integrator", "integrator_names", "make_integrator",
    "kkt_accelerations", "project_position", "project_velocity",
]

ForceFunction = Callable[[float], np.ndarray]

#: name -> integrator class, in registration order (the default first)
METHODS: dict[str, type["Integrator"]] = {}


@dataclass(frozen=True)
class IntegratorState:
    """What an integrator needs to take the next step (arrays not to be modified).

    ``q``, ``qd``, ``qdd`` (12,) in eq. 14 order; ``lam`` (6 + n_locked,) the
    multipliers of [g; L q] (N for loop rows and slider locks; the slider
    reaction, i.e. the effort the lock supplies, is -lam[6:]).
    ``memory`` holds past (q, qd) pairs for multistep methods, newest first,
    one internal step apart; ``f_last`` the generalized force (12,) the last
    step ended with.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    lam: np.ndarray
    newton_iterations: int = 0
    memory: tuple = field(default=(), repr=False)
    f_last: np.ndarray | None = field(default=None, repr=False)  #: generalized force at the end of the last step


def _solve(K: np.ndarray, rhs: np.ndarray, what: str) -> np.ndarray:
    try:
        x = np.linalg.solve(K, rhs)
    except np.linalg.LinAlgError:
        raise ConvergenceError(f"{what}: the matrix is singular (a type-I singularity or a locked-up mechanism)") from None
    if not np.isfinite(x).all():
        raise ConvergenceError(f"{what}: non-finite solution (the state left the model's domain)")
    return x


def _kkt_matrix(M: np.ndarray, Ge: np.ndarray) -> np.ndarray:
    n, m = M.shape[0], Ge.shape[0]
    K = np.zeros((n + m, n + m))
    K[:n, :n] = M
    K[:n, n:] = Ge.T
    K[n:, :n] = Ge
    return K


def kkt_accelerations(
    k: dy.ModelConstants, q: np.ndarray, qd: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(qdd, lam) from the index-1 form of eq. 17: [[M, Ge^T],[Ge, 0]] [qdd; lam] = [f - b; -Gedot qd].

    ``f`` = tau + Q_ext (12,). lam has 6 + n_locked entries.
    """
    M = dy.mass_matrix(k, q)
    Ge = dy.extended_constraint_jacobian(k, q)
    rhs = np.concatenate([f - dy.bias_forces(k, q, qd), -dy.extended_constraint_bias(k, q, qd)])
    x = _solve(_kkt_matrix(M, Ge), rhs, "KKT system of the forward dynamics")
    return x[: dy.N_Q], x[dy.N_Q:]


def project_position(
    k: dy.ModelConstants, q: np.ndarray, *, tol: float = 1e-14, max_iterations: int = 10
) -> np.ndarray:
    """q moved onto [g(q); L q] = 0 by Newton with minimum-norm steps in the metric of M(q).

    Each step dq = -M^-1 Ge^T (Ge M^-1 Ge^T)^-1 ge solves the KKT system
    [[M, Ge^T],[Ge, 0]] [dq; nu] = [0; -ge].  ``tol`` (m): max |ge| accepted.
    """
    q = np.array(q, dtype=float)
    M = dy.mass_matrix(k, q)  # the metric, held over the (tiny) correction
    for _ in range(max_iterations + 1):
        ge = dy.extended_constraints(k, q)
        if np.abs(ge).max() <= tol:
            return q
        Ge = dy.extended_constraint_jacobian(k, q)
        rhs = np.concatenate([np.zeros(dy.N_Q), -ge])
        q += _solve(_kkt_matrix(M, Ge), rhs, "position projection")[: dy.N_Q]
    raise ConvergenceError(
        f"position projection onto g(q) = 0 did not reach {tol:g} m in {max_iterations} Newton steps "
        f"(max |g| = {np.abs(ge).max():.3g} m)"
    )


def project_velocity(k: dy.ModelConstants, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """qd projected M-orthogonally onto Ge(q) qd = 0 (removes only constraint-violating motion)."""
    M = dy.mass_matrix(k, q)
    Ge = dy.extended_constraint_jacobian(k, q)
    rhs = np.concatenate([np.zeros(dy.N_Q), -Ge @ qd])
    return qd + _solve(_kkt_matrix(M, Ge), rhs, "velocity projection")[: dy.N_Q]


class Integrator(ABC):
    """Base class of the forward-dynamics integrators (the contract, after scipy's ``OdeSolver``).

    1. The constructor takes the robot (a description, a bundled name or its
       :class:`~pkm_sim.dynamics.ModelConstants`) and keyword options only (the
       tolerances, each with a default and a unit in the class doc); a bad
       option raises ValueError naming it, its value and the valid range.
    2. :meth:`initial_state` gives the :class:`IntegratorState` at a consistent
       (q, qd) under the generalized force f0, including any history the first
       step of the method needs.
    3. :meth:`step` advances a state by one step ``h`` (s) from ``t`` (s) under
       ``force(t) -> (12,)`` and returns the new state; the input state is never
       modified.  There is no status flag: a step either returns a state or
       raises :class:`~pkm_sim.ConvergenceError` (Newton or projection did not
       reach the tolerance, or the state left the model's domain).
    4. ``newton_iterations`` of the returned state counts the iterations of the
       step (0 for an explicit method); ``lam`` holds the multipliers of
       [g; L q] at the end of the step.
    5. A method is data on its class: ``name`` (the registry key, set by
       :func:`register_integrator`), ``order`` (of the global error under a smooth
       force) and, where the method is a family, its coefficients (``_BDF``).
    """

    name: str = "?"
    order: int = 0

    @abstractmethod
    def initial_state(self, q: np.ndarray, qd: np.ndarray, f0: np.ndarray, h: float) -> IntegratorState:
        """State at a consistent (q, qd) under the generalized force f0 (12,), for steps of h (s)."""

    @abstractmethod
    def step(self, t: float, h: float, s: IntegratorState, force: ForceFunction, *, held: bool = False) -> IntegratorState:
        """One step of h (s) from t (s); ``held``: the force is constant over the step and may have jumped at t."""


_I = TypeVar("_I", bound=type[Integrator])


def register_integrator(name: str) -> Callable[[_I], _I]:
    """Class decorator: make an :class:`Integrator` subclass available as ``name`` (the first registered is the default)."""

    def deco(cls: _I) -> _I:
        if not (isinstance(cls, type) and issubclass(cls, Integrator)):
            raise TypeError(f"register_integrator({name!r}): expected an Integrator subclass, got {cls!r}")
        if name in METHODS and METHODS[name] is not cls:
            raise ValueError(f"integrator {name!r} is already registered ({METHODS[name].__name__})")
        cls.name = name
        METHODS[name] = cls
        return cls

    return deco


def integrator_names() -> tuple[str, ...]:
    """The registered integrator names, the default first."""
    return tuple(METHODS)


def _positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")
    return float(value)


def _count(name: str, value: int, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name}: expected an integer >= {lo}, got {value!r}")
    return int(value)


@register_integrator("kkt_rk4")
class KKTRungeKutta4(Integrator):
    """Index-1 KKT form, classical RK4, projection of q and qd after each step (``"kkt_rk4"``).

    ``projection_tol`` (m): |g| accepted by the position projection.
    """

    order = 4

    def __init__(self, robot: dy.RobotLike, *, projection_tol: float = 1e-14, max_projection_iterations: int = 10):
        self.k = dy.model_constants(robot)
        self.projection_tol = _positive("projection_tol", projection_tol)
        self.max_projection_iterations = _count("max_projection_iterations", max_projection_iterations, 0)

    def initial_state(self, q: np.ndarray, qd: np.ndarray, f0: np.ndarray, h: float) -> IntegratorState:
        """State at a consistent (q, qd) under the generalized force f0 (h, s, unused here)."""
        qdd, lam = kkt_accelerations(self.k, q, qd, f0)
        return IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, f_last=f0)

    def step(self, t: float, h: float, s: IntegratorState, force: ForceFunction, *, held: bool = False) -> IntegratorState:
        """One step of h (s) from t (s); ``held`` (force constant over the step) needs no special care here."""
        k = self.k

        def acc(tt: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            return kkt_accelerations(k, q, qd, force(tt))[0]

        q0, v0 = s.q, s.qd
        a1 = acc(t, q0, v0)  # not s.qdd: the held effort may have changed at t
        q2, v2 = q0 + 0.5 * h * v0, v0 + 0.5 * h * a1
        a2 = acc(t + 0.5 * h, q2, v2)
        q3, v3 = q0 + 0.5 * h * v2, v0 + 0.5 * h * a2
        a3 = acc(t + 0.5 * h, q3, v3)
        q4, v4 = q0 + h * v3, v0 + h * a3
        a4 = acc(t + h, q4, v4)
        q = q0 + (h / 6.0) * (v0 + 2.0 * v2 + 2.0 * v3 + v4)
        qd = v0 + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        q = project_position(k, q, tol=self.projection_tol, max_iterations=self.max_projection_iterations)
        qd = project_velocity(k, q, qd)
        f_end = force(t + h)
        qdd, lam = kkt_accelerations(k, q, qd, f_end)  # left limit at t + h
        return IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, f_last=f_end)


# BDF coefficients: q_{n+1} - sum_j alpha_j q_{n-j} = h beta0 qdot_{n+1}
_BDF = {1: (np.array([1.0]), 1.0), 2: (np.array([4.0 / 3.0, -1.0 / 3.0]), 2.0 / 3.0)}


class BDFIndex3(Integrator):
    """The paper's method: index-3 DAE (eq. 21) by fixed-step BDF of order 1 or 2, Newton + dogleg.

    The family; :class:`BDF2` (``"bdf2"``) and :class:`BDF1` (``"bdf1"``) are its
    registered members.  ``order`` (1 or 2) defaults to the class's.

    Step equations for the unknowns z = (q, Lam), Lam = (h beta0)^2 lam, with
    u = (q - psi_q) / (h beta0) and u' = (u - psi_u) / (h beta0):

        F1 = M(q) (q - psi_q - h beta0 psi_u) + (h beta0)^2 (b(q, u) - f(t + h)) + Ge(q)^T Lam = 0
        F2 = [g(q); L q] = 0

    Tolerances (scipy-style, on the scaled residual: F1 rows divided by the
    constant diagonal of M, so every row is a displacement in m or rad):
    ``ftol`` on max |F|, ``xtol`` on the max Newton increment; ``max_iterations``;
    ``initial_radius`` of the trust region (scaled units).  ``history_shift``:
    treat zero-order-hold jumps of the force exactly (see :meth:`_shift_history`);
    off gives the textbook method, first order under a zero-order hold.
    """

    order = 2

    def __init__(
        self, robot: dy.RobotLike, order: int | None = None, *, ftol: float = 1e-13, xtol: float = 1e-14,
        max_iterations: int = 30, initial_radius: float = 0.1, history_shift: bool = True,
    ):
        order = type(self).order if order is None else order
        if isinstance(order, bool) or order not in _BDF:
            raise ValueError(f"order: expected 1 or 2, got {order!r}")
        self.k = dy.model_constants(robot)
        self.order = order
        self.name = f"bdf{order}"
        self.ftol, self.xtol = _positive("ftol", ftol), _positive("xtol", xtol)
        self.max_iterations = _count("max_iterations", max_iterations, 1)
        self.initial_radius = _positive("initial_radius", initial_radius)
        self.history_shift = bool(history_shift)
        M0 = dy.mass_matrix(self.k, np.zeros(dy.N_Q))
        n_c = 6 + self.k.lock.shape[0]
        self._row_scale = np.concatenate([1.0 / np.diag(M0), np.ones(n_c)])  # diag(M) is constant
        m_ref = float(np.diag(M0).max())
        self._var_scale = np.concatenate([np.ones(dy.N_Q), np.full(n_c, 1.0 / m_ref)])  # Lam in kg m

    def initial_state(self, q: np.ndarray, qd: np.ndarray, f0: np.ndarray, h: float) -> IntegratorState:
        """State at a consistent (q, qd) under f0, with a history for a first BDF2 step of h (s).

        The past point is the backward Taylor expansion of the exact solution,
        (q - h qd + h^2/2 qdd, qd - h qdd), with the consistent qdd of the KKT
        form: locally third order, unlike a BDF1 starting step.
        """
        qdd, lam = kkt_accelerations(self.k, q, qd, f0)
        memory = ((q - h * qd + 0.5 * h * h * qdd, qd - h * qdd),) if self.order == 2 else ()
        return IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, memory=memory, f_last=f0)

    def _shift_history(self, s: IntegratorState, f: np.ndarray, h: float) -> tuple:
        """History as if the new held force f had acted over it (zero-order-hold jump at t).

        At a jump of the force q and qd are continuous and qdd jumps by
        da = [[M, Ge^T],[Ge, 0]]^-1 [f - f_last; 0].  A BDF2 stencil across the
        kink would see a qdd error of da / 2 (first-order global error under a
        zero-order hold); moving the past point to (q_-1 + h^2/2 da, qd_-1 - h da)
        makes the stencil smooth again.
        """
        if not s.memory or s.f_last is None:
            return s.memory
        df = f - s.f_last
        if not np.any(df):
            return s.memory
        K = _kkt_matrix(dy.mass_matrix(self.k, s.q), dy.extended_constraint_jacobian(self.k, s.q))
        da = _solve(K, np.concatenate([df, np.zeros(K.shape[0] - dy.N_Q)]), "BDF history shift")[: dy.N_Q]
        (qm, um), rest = s.memory[0], s.memory[1:]
        return ((qm + 0.5 * h * h * da, um - h * da),) + rest

    # -- step equations and their analytic Jacobian
    def step_residual(self, z: np.ndarray, psi_q: np.ndarray, psi_u: np.ndarray, hb: float, f: np.ndarray):
        """(F, cache): the unscaled step equations [F1; F2] at z = [q; Lam] (see the class doc).

        ``psi_q``, ``psi_u`` the history sums of the BDF formula, ``hb`` = h beta0 (s),
        ``f`` the generalized force at t + h; ``cache`` feeds :meth:`step_jacobian`.
        """
        k, n = self.k, dy.N_Q
        q, Lam = z[:n], z[n:]
        u = (q - psi_q) / hb
        M = dy.mass_matrix(k, q)
        Ge = dy.extended_constraint_jacobian(k, q)
        F1 = M @ (q - psi_q - hb * psi_u) + hb**2 * (dy.bias_forces(k, q, u) - f) + Ge.T @ Lam
        return np.concatenate([F1, dy.extended_constraints(k, q)]), (M, Ge, u)

    def step_jacobian(self, z: np.ndarray, psi_q: np.ndarray, psi_u: np.ndarray, hb: float, cache) -> np.ndarray:
        """dF/dz, analytic: [[M + dM/dq (q - psi_q - hb psi_u) + hb^2 db/dq + hb db/dqd + d(G^T Lam)/dq, Ge^T], [Ge, 0]]."""
        k, n = self.k, dy.N_Q
        M, Ge, u = cache
        q, Lam = z[:n], z[n:]
        Bq, Bv = dy.bias_jacobians(k, q, u)
        J11 = (
            M
            + dy.mass_matrix_derivative_product(k, q, q - psi_q - hb * psi_u)
            + hb**2 * Bq + hb * Bv  # du/dq = I / (h beta0)
            + dy.constraint_force_jacobian(k, q, Lam[:6])
        )
        return _kkt_matrix(J11, Ge)  # same constraint blocks as the KKT matrix

    def step(self, t: float, h: float, s: IntegratorState, force: ForceFunction, *, held: bool = False) -> IntegratorState:
        """One BDF step of h (s) from t (s) (BDF1 while the history is short).

        ``held``: the force is constant over the step and may have jumped at t
        (zero-order hold); the history is then shifted (:meth:`_shift_history`)
        when ``history_shift`` is on.
        """
        n = dy.N_Q
        f = np.asarray(force(t + h), dtype=float)
        memory = self._shift_history(s, f, h) if (held and self.history_shift and self.order > 1) else s.memory
        order = min(self.order, 1 + len(memory))
        alpha, beta0 = _BDF[order]
        qs = [s.q] + [m[0] for m in memory[: order - 1]]
        us = [s.qd] + [m[1] for m in memory[: order - 1]]
        psi_q = sum(a * x for a, x in zip(alpha, qs))
        psi_u = sum(a * x for a, x in zip(alpha, us))
        hb = h * beta0
        z0 = np.concatenate([s.q + h * s.qd + 0.5 * h * h * s.qdd, hb**2 * s.lam])  # Taylor predictor
        z, iters = self._dogleg(z0, psi_q, psi_u, hb, f, t)
        q = z[:n]
        qd = (q - psi_q) / hb
        qdd = (qd - psi_u) / hb
        lam = z[n:] / hb**2
        memory = ((s.q, s.qd),) + memory[: self.order - 2] if self.order > 1 else ()
        return IntegratorState(q=q, qd=qd, qdd=qdd, lam=lam, newton_iterations=iters, memory=memory, f_last=f)

    def _dogleg(self, z0, psi_q, psi_u, hb, f, t):
        """Powell's dogleg trust region on 1/2 |S F(z)|^2 in the scaled variables D z."""
        S, D = self._row_scale, self._var_scale
        z = z0.copy()
        F, cache = self.step_residual(z, psi_q, psi_u, hb, f)
        F = S * F
        radius = self.initial_radius
        for it in range(1, self.max_iterations + 1):
            if not np.isfinite(F).all():
                break
            if np.abs(F).max() <= self.ftol:
                return z, it - 1
            J = (S[:, None] * self.step_jacobian(z, psi_q, psi_u, hb, cache)) / D[None, :]  # in scaled variables
            try:
                pn = np.linalg.solve(J, -F)
            except np.linalg.LinAlgError:
                pn = None
            if pn is not None and np.linalg.norm(pn) <= radius:
                p = pn
            else:
                g = J.T @ F
                Jg = J @ g
                pc = -(g @ g) / (Jg @ Jg) * g
                if pn is None or np.linalg.norm(pc) >= radius:
                    p = -radius * g / np.linalg.norm(g)
                else:  # on the segment pc -> pn where |p| = radius
                    d = pn - pc
                    a, b, c = d @ d, 2 * pc @ d, pc @ pc - radius**2
                    p = pc + (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a) * d
            z_try = z + p / D
            F_try, cache_try = self.step_residual(z_try, psi_q, psi_u, hb, f)
            F_try = S * F_try
            predicted = F @ F - (F + J @ p) @ (F + J @ p)
            actual = F @ F - F_try @ F_try if np.isfinite(F_try).all() else -np.inf
            rho = actual / predicted if predicted > 0 else (1.0 if actual >= 0 else -1.0)
            step = np.linalg.norm(p)
            if rho < 0.25:
                radius = 0.25 * step
            elif rho > 0.75 and step >= 0.99 * radius:
                radius = 2.0 * radius
            if rho > 1e-4 or (actual >= 0 and np.abs(F_try).max() <= self.ftol):
                z, F, cache = z_try, F_try, cache_try
                if np.abs(p).max() <= self.xtol and np.abs(F).max() <= 1e3 * self.ftol:
                    return z, it
            if radius < 1e-300:
                break
        raise ConvergenceError(
            f"{self.name}: Newton (dogleg) did not converge in the step from t = {t:.9g} s "
            f"(max scaled residual {np.abs(F).max():.3g} after {self.max_iterations} iterations, ftol {self.ftol:g})"
        )


@register_integrator("bdf2")
class BDF2(BDFIndex3):
    """:class:`BDFIndex3` of order 2 (``"bdf2"``, the paper's method)."""

    order = 2


@register_integrator("bdf1")
class BDF1(BDFIndex3):
    """:class:`BDFIndex3` of order 1 (``"bdf1"``, implicit Euler on the index-3 DAE)."""

    order = 1


#: Integrator names, the default first (the registry's keys at import).
INTEGRATORS: tuple[str, ...] = integrator_names()


def make_integrator(name: str, robot: dy.RobotLike, **options) -> Integrator:
    """The integrator registered as ``name`` (see :func:`integrator_names`) with its keyword options.

    >>> from pkm_sim import load_robot
    >>> make_integrator("bdf2", load_robot("3prrr"), ftol=1e-12).order
    2
    >>> make_integrator("rk45", load_robot("3prrr"))
    Traceback (most recent call last):
    ...
    ValueError: integrator: expected one of ['kkt_rk4', 'bdf2', 'bdf1'], got 'rk45'
    """
    cls = METHODS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"integrator: expected one of {list(METHODS)}, got {name!r}")
    return cls(robot, **options)
