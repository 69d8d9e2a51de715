"""The ROS-free simulator that the simulator node wraps.

    sim = pkm_sim.Simulator("3prrr", dt=1e-3, integrator="kkt_rk4")
    sim.reset(pose, zeta, branches=(1, 1, 1))      # consistent initial state (at rest by default)
    state = sim.step(effort, wrench=(0.0, 0.0, 0.0))  # one control period, efforts held

One :meth:`Simulator.step` advances one control period ``dt`` (s) in
``substeps`` internal steps of the integrator (:data:`pkm_sim.INTEGRATORS`).
``effort`` (6,) is in actuator order [theta1 theta2 theta3 zeta1 zeta2 zeta3]
(N m, N) and is held over the period (zero-order hold); the zeta entries of
locked chains are ignored.  ``wrench`` = [Fx, Fy, Mz] (N, N, N m) acts on the
platform at its centre.  Either may instead be a callable of the simulation
time ``f(t) -> (6,)`` / ``(3,)``, evaluated at the integrator's own stage times
(for an exact feed-forward of a planned trajectory).

If a step cannot be completed (Newton or projection does not converge, the
state leaves the model's domain) :class:`~pkm_sim.ConvergenceError` is raised
and the simulator keeps the last good state.  States are immutable
:class:`SimState` snapshots: ``saved = sim.state`` ... ``sim.set_state(saved)``
restores exactly (including the BDF history).
"""
from __future__ import annotations

import math
from typing import Callable, Sequence, Union

import numpy as np

from . import dynamics as dy
from . import kinematics as kin
from .errors import ConvergenceError
from .integrators import INTEGRATORS, IntegratorState, integrator_names, make_integrator
from .robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription, load_robot
from .sim_state import SimState

__all__ = ["Simulator"]

ArrayOrFunction = Union[Sequence[float], np.ndarray, Callable[[float], Sequence[float]]]
_NO_WRENCH = (0.0, 0.0, 0.0)  # the default wrench (N, N, N m), recognised by identity on the hot path


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # a copy
    a.setflags(write=False)
    return a


class Simulator:
    """Forward dynamics of one robot over control periods of ``dt`` (s).

    Parameters: ``robot`` a :class:`~pkm_sim.RobotDescription` or a bundled name
    (``"3prrr"``); ``dt`` the control period (s, > 0); ``integrator`` one of
    :data:`pkm_sim.INTEGRATORS` (default the first, ``"kkt_rk4"``);
    ``substeps`` internal integrator steps per period (>= 1; fixed, so the BDF
    step stays constant); ``margin_measure`` ``"det"`` or ``"sigma"`` for
    :attr:`SimState.type2_margin` (see :func:`pkm_sim.kinematics.type2_margin`);
    ``integrator_options`` go to the integrator (e.g. ``ftol``, ``xtol``,
    ``max_iterations`` for BDF, ``projection_tol`` for kkt_rk4).  ``backend``
    ``"fast"`` (default) steps held efforts with the compiled kernels of
    :mod:`pkm_sim.compiled` (:mod:`pkm_sim.compiled.stepper`); ``"numpy"`` with the readable reference of
    :mod:`pkm_sim.integrators` (callable efforts always run on the reference; with
    ``"fast"`` each instance's ``step`` is bound to :meth:`_held_step`, which sends held
    efforts straight to the compiled stepper).  Where the compiled kernels cannot be had (numba
    cannot be imported), ``"fast"`` runs the reference with one :class:`~pkm_sim.compiled.fallback.NumpyFallbackWarning`
    per process, and :attr:`backend` reads ``"numpy"``.

    The simulator must be :meth:`reset` before the first :meth:`step`.
    """

    def __init__(
        self,
        robot: RobotDescription | str,
        dt: float = 1e-3,
        integrator: str = INTEGRATORS[0],
        *,
        substeps: int = 1,
        margin_measure: str = "det",
        backend: str = "fast",
        **integrator_options,
    ):
        self.robot = load_robot(robot) if not isinstance(robot, RobotDescription) else robot
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or not 0.0 < dt <= 1.0:
            raise ValueError(f"dt: expected a control period in (0, 1] s, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or not 1 <= substeps <= 100000:
            raise ValueError(f"substeps: expected an integer in [1, 100000], got {substeps!r}")
        if integrator not in integrator_names():
            raise ValueError(f"integrator: expected one of {list(integrator_names())}, got {integrator!r}")
        if margin_measure not in ("det", "sigma"):
            raise ValueError(f"margin_measure: expected 'det' or 'sigma', got {margin_measure!r}")
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps  #: s, the integrator's internal step
        self.integrator_name = integrator
        self.margin_measure = margin_measure
        self._k = dy.model_constants(self.robot)
        self._integrator = make_integrator(integrator, self._k, **integrator_options)
        self._state: SimState | None = None
        if backend not in ("fast", "numpy"):
            raise ValueError(f"backend: expected 'fast' (compiled, pkm_sim.compiled) or 'numpy' (the readable reference), "
                             f"got {backend!r}")
        self.backend = backend
        self._fast = None
        if backend == "fast":  # the same method compiled (pkm_sim.compiled), tested against this reference
            from .compiled import fallback, stepper

            try:
                self._fast = stepper.make_stepper(self.robot, integrator, self.dt, self.substeps,
                                                  margin_measure=margin_measure, **integrator_options)
            except ImportError as exc:  # no numba: the reference, said once
                fallback.warn_numpy_fallback("simulator", exc)
                self.backend = "numpy"
            else:
                self.step = self._held_step()  # type: ignore[method-assign]  # held efforts: one call less

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> SimState:
        """The current state (an immutable snapshot)."""
        if self._state is None:
            raise RuntimeError("Simulator: call reset(pose, zeta, branches) before using the state")
        return self._state

    @property
    def t(self) -> float:
        """Simulation time (s)."""
        return self.state.t

    def set_state(self, state: SimState) -> SimState:
        """Restore a state previously read from :attr:`state` (of a simulator of the same robot)."""
        if not isinstance(state, SimState):
            raise TypeError(f"state: expected a SimState, got {type(state).__name__}")
        if state.lam.shape != (6 + self._k.lock.shape[0],):
            raise ValueError(f"state: its multipliers have shape {state.lam.shape}, not those of robot {self.robot.name!r}")
        if self._fast is not None:
            self._fast.load_state(state)
        self._state = state
        return state

    def reset(
        self,
        pose: Sequence[float],
        zeta: Sequence[float] | None = None,
        branches: Sequence[int] | None = None,
        *,
        pose_rate: Sequence[float] = (0.0, 0.0, 0.0),
        zeta_rate: Sequence[float] = (0.0, 0.0, 0.0),
        t: float = 0.0,
    ) -> SimState:
        """Start from a consistent state: q by inverse kinematics, qd from G qd = 0.

        ``pose`` [x, y, alpha] (m, m, rad); ``zeta`` (m, default 0; locked
        chains must be 0); ``branches`` per chain +1/-1 (default the robot's);
        ``pose_rate`` (m/s, rad/s) and ``zeta_rate`` (m/s) default to rest
        (the rates of locked chains must be 0); ``t`` the start time (s).
        """
        zeta = (0.0, 0.0, 0.0) if zeta is None else zeta
        zr = dy.as_vector("zeta_rate", zeta_rate, 3)
        if np.any(zr[self.robot.locked] != 0.0):
            locked = (np.flatnonzero(self.robot.locked) + 1).tolist()
            raise ValueError(f"zeta_rate: locked chains {locked} need 0, got {zr.tolist()}")
        if not math.isfinite(t):
            raise ValueError(f"t: expected a finite start time (s), got {t!r}")
        q, qd, _ = dy.complete_state(self._k, pose, pose_rate, (0.0, 0.0, 0.0), zeta, zr, (0.0, 0.0, 0.0), branches)
        if self._fast is not None:
            self._state = self._fast.reset_state(q, qd, float(t))
            return self._state
        zero_effort = np.zeros(6)
        s = self._integrator.initial_state(q, qd, dy.generalized_force(self._k, zero_effort), self.h)
        self._state = self._make_state(float(t), s, zero_effort, np.zeros(3))
        return self._state

    # ------------------------------------------------------------------ stepping
    def step(self, effort: ArrayOrFunction, wrench: ArrayOrFunction = _NO_WRENCH) -> SimState:
        """Advance one control period ``dt`` and return the new state.

        ``effort`` (6,) actuator order (N m, N), held over the period, or a
        callable ``effort(t)``; ``wrench`` (3,) [Fx, Fy, Mz] (N, N, N m) or a callable.
        Raises ValueError for bad input and ConvergenceError if the step fails
        (the state is then unchanged).

        Example: from rest with no effort the 3RRR stays at rest; one period later
        t = dt and the loops are still closed:

        >>> sim = Simulator("3rrr", dt=1e-3, backend="numpy")
        >>> s0 = sim.reset([0.0, 0.0, 0.0])
        >>> s1 = sim.step([0.0] * 6)
        >>> s1.t, s1.pose.tolist() == s0.pose.tolist(), float(abs(s1.qd).max())
        (0.001, True, 0.0)
        >>> s1.constraint_residual < 1e-14
        True
        """
        held = not (callable(effort) or callable(wrench))  # (compiled backend, held: see _held_step)
        s0 = self.state  # raises before reset
        k = self._k
        if not held:
            e_held = None if callable(effort) else dy.as_vector("effort", effort, 6)
            w_held = None if callable(wrench) else dy.as_vector("wrench", wrench, 3)

            def force(tt: float) -> np.ndarray:
                e = e_held if e_held is not None else dy.as_vector("effort", effort(tt), 6)
                w = w_held if w_held is not None else dy.as_vector("wrench", wrench(tt), 3)
                return dy.generalized_force(k, e, w)
        else:
            e = dy.as_vector("effort", effort, 6)
            w = dy.as_vector("wrench", wrench, 3)
            f_held = dy.generalized_force(k, e, w)

            def force(tt: float) -> np.ndarray:
                return f_held

        y = IntegratorState(q=s0.q, qd=s0.qd, qdd=s0.qdd, lam=s0.lam, memory=s0.memory, f_last=s0.f_last)
        iterations = 0
        t = s0.t
        try:
            for n in range(self.substeps):
                y = self._integrator.step(t, self.h, y, force, held=held and n == 0)
                iterations += y.newton_iterations
                t = s0.t + (n + 1) * self.h
            if not (np.isfinite(y.q).all() and np.isfinite(y.qd).all() and np.isfinite(y.qdd).all()
                    and np.isfinite(y.lam).all()):
                raise ConvergenceError("the state became non-finite")
        except ConvergenceError as exc:
            raise ConvergenceError(
                f"Simulator ({self.integrator_name}, h = {self.h:g} s): step from t = {s0.t:.9g} s failed at "
                f"t = {t:.9g} s: {exc}; the state is left at t = {s0.t:.9g} s"
            ) from exc
        t_end = s0.t + self.dt
        applied_e = np.asarray(effort(t_end) if callable(effort) else effort, dtype=float).copy()
        applied_e[3:][self.robot.locked] = 0.0
        applied_w = np.asarray(wrench(t_end) if callable(wrench) else wrench, dtype=float)
        y = IntegratorState(q=y.q, qd=y.qd, qdd=y.qdd, lam=y.lam, newton_iterations=iterations, memory=y.memory,
                            f_last=y.f_last)
        self._state = self._make_state(t_end, y, applied_e, applied_w)
        if self._fast is not None:  # a callable effort/wrench ran on the reference: continue from its state
            self._fast.load_state(self._state)
        return self._state

    def _held_step(self) -> Callable[..., SimState]:
        """:meth:`step` specialised for the compiled backend: held (array) efforts go straight
        to the stepper (about 0.3 us less per period than through the method), anything else
        (callables, a step before reset) to :meth:`step` itself."""
        general = Simulator.step.__get__(self)
        from .compiled.stepper import ZERO_WRENCH as zero

        step_state, no_wrench = self._fast.step_state, _NO_WRENCH

        def step(effort: ArrayOrFunction, wrench: ArrayOrFunction = no_wrench) -> SimState:
            if wrench is no_wrench:
                wrench = zero
            elif callable(wrench):
                return general(effort, wrench)
            if callable(effort) or self._state is None:
                return general(effort, wrench)
            s = step_state(effort, wrench)
            self._state = s
            return s

        step.__doc__ = Simulator.step.__doc__
        return step

    def run(self, n_steps: int, effort: ArrayOrFunction, wrench: ArrayOrFunction = _NO_WRENCH) -> list[SimState]:
        """``n_steps`` periods under the same effort/wrench (arrays held, or callables of t); the states."""
        return [self.step(effort, wrench) for _ in range(int(n_steps))]

    # ------------------------------------------------------------------ helpers
    def _make_state(self, t: float, y: IntegratorState, effort: np.ndarray, wrench: np.ndarray) -> SimState:
        k, q = self._k, y.q
        A, _ = kin.jacobian_matrices(self.robot, q[POSE_IDX], q[THETA_IDX], q[BETA_IDX], q[ZETA_IDX], check_stroke=False)
        Ge = dy.extended_constraint_jacobian(k, q)
        memory = tuple((_frozen(mq), _frozen(mu)) for mq, mu in y.memory)
        return SimState(
            t=t, q=_frozen(q), qd=_frozen(y.qd), qdd=_frozen(y.qdd), lam=_frozen(y.lam),
            effort=_frozen(effort), wrench=_frozen(wrench),
            det_A_normalized=float(kin.det_A_normalized(A, self.robot)),
            type2_margin=float(kin.type2_margin(A, self.robot, self.margin_measure)),
            constraint_residual=float(np.abs(dy.extended_constraints(k, q)).max()),
            velocity_residual=float(np.abs(Ge @ y.qd).max()),
            newton_iterations=int(y.newton_iterations), memory=memory,
            f_last=None if y.f_last is None else _frozen(y.f_last),
        )

    def __repr__(self) -> str:
        t = "unset" if self._state is None else f"{self._state.t:.6g} s"
        return (f"Simulator(robot={self.robot.name!r}, dt={self.dt:g}, integrator={self.integrator_name!r}, "
                f"substeps={self.substeps}, t={t})")
