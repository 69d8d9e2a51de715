"""The simulation state :class:`SimState` (immutable), what every backend of
:class:`pkm_sim.Simulator` returns: the numpy reference (:mod:`pkm_sim.simulator`) and the
compiled stepper (:mod:`pkm_sim.compiled.stepper`, whose block-backed states subclass it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .robot import ACTUATOR_IDX, BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX

__all__ = ["SimState"]


@dataclass(frozen=True)
class SimState:
    """One simulation state (immutable; arrays are read-only copies). SI units, radians.

    ``q``, ``qd``, ``qdd`` (12,) in eq. 14 order; ``lam`` (6 + n_locked,) the
    multipliers of the loop constraints (N) and of the slider locks (the
    locked sliders' reactions are ``-lam[6:]``, N).  ``effort`` (6,, actuator
    order, N m and N, locked zeta entries 0) and ``wrench`` (3,) are those
    applied over the step that ended at ``t`` (for a callable: the value at
    ``t``).  ``constraint_residual`` = max |g(q)| (m, locks included),
    ``velocity_residual`` = max |G qd| (m/s); ``newton_iterations`` is the
    number of Newton iterations of the step (0 for explicit methods).
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    lam: np.ndarray
    effort: np.ndarray
    wrench: np.ndarray
    det_A_normalized: float
    type2_margin: float
    constraint_residual: float
    velocity_residual: float
    newton_iterations: int = 0
    memory: tuple = field(default=(), repr=False, compare=False)  #: integrator history (BDF)
    f_last: np.ndarray | None = field(default=None, repr=False, compare=False)  #: generalized force at t

    @property
    def pose(self) -> np.ndarray:
        """[x, y, alpha] (m, m, rad) of the platform."""
        return self.q[POSE_IDX]

    @property
    def pose_velocity(self) -> np.ndarray:
        """[xdot, ydot, alphadot] (m/s, m/s, rad/s)."""
        return self.qd[POSE_IDX]

    @property
    def actuator_position(self) -> np.ndarray:
        """Theta = [theta1 theta2 theta3 zeta1 zeta2 zeta3] (rad, m), eq. 8."""
        return self.q[ACTUATOR_IDX]

    @property
    def actuator_velocity(self) -> np.ndarray:
        """Thetadot in actuator order (rad/s, m/s)."""
        return self.qd[ACTUATOR_IDX]

    @property
    def theta(self) -> np.ndarray:
        return self.q[THETA_IDX]

    @property
    def beta(self) -> np.ndarray:
        return self.q[BETA_IDX]

    @property
    def zeta(self) -> np.ndarray:
        return self.q[ZETA_IDX]

    def joint_effort(self, locked: np.ndarray) -> np.ndarray:
        """Efforts (9,) of the chain joints in q order (``JOINT_NAMES``): the applied actuator effort
        (N m on theta_i, N on zeta_i), the lock's reaction -lam on a locked slider (N), 0 on beta_i.
        ``locked``: the indices of the locked chains (``np.flatnonzero(robot.locked)``), in lam's order."""
        eff = np.zeros(9)
        e = self.effort
        eff[THETA_IDX] = e[:3]
        eff[ZETA_IDX] = e[3:]
        if locked.size:
            eff[ZETA_IDX[locked]] = -self.lam[6:6 + locked.size]
        return eff
