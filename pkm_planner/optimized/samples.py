"""The kinematic constraint values of a profile along the sample grid of a path: the type-II margin,
the legs' reach measure and their zeta-gradients, the margins of the statically deflected states."""
from __future__ import annotations

import math

import numpy as np

from pkm_sim import kinematics as K
from pkm_sim.robot import RobotDescription

from ..trajectory import PosePath
from .options import OptimizerOptions

__all__ = ["ProfileSamples", "profile_kernels"]


class ProfileSamples:
    """Poses along the path at (move k, tau) samples and the kinematic constraint values: by the compiled
    kernels of :mod:`pkm_sim.compiled.profile` where numba imports (:meth:`evaluate_numpy` is the readable
    reference they are tested against), the deflected margins of ``opts.design_wrench`` too."""

    def __init__(self, robot: RobotDescription, path: PosePath, branches, moves, dt: float,
                 opts: OptimizerOptions | None = None) -> None:
        self.robot = robot
        self.branches = branches
        self.opts = opts or OptimizerOptions()
        self._kernels = profile_kernels(robot, branches, self.opts)
        ks, taus = [], []
        for k, (_t0, T) in enumerate(moves):
            n = max(2, int(math.ceil(T / dt - 1e-9)) + 1)
            ks.append(np.full(n, k))
            taus.append(np.linspace(0.0, 1.0, n))
        if moves:
            self.k = np.concatenate(ks)
            self.tau = np.concatenate(taus)
            t0 = np.array([m[0] for m in moves])
            T = np.array([m[1] for m in moves])
            self.t = t0[self.k] + self.tau * T[self.k]
            self.t[self.tau == 1.0] = (t0 + T)[self.k[self.tau == 1.0]]
        else:
            self.k = np.zeros(1, int)
            self.tau = np.zeros(1)
            self.t = np.array([path.start_time])
        X = path.sample(self.t)[0]
        if moves:  # the end of each move: the next pose exactly (path.evaluate holds it there too)
            end = self.tau == 1.0
            X[end] = path.poses[self.k[end] + 1]
        self.X = X

    def with_poses(self, X: np.ndarray) -> "ProfileSamples":
        """The same evaluation at other poses X (N, 3)."""
        out = ProfileSamples.__new__(ProfileSamples)
        out.robot, out.branches, out.opts, out._kernels = self.robot, self.branches, self.opts, self._kernels
        out.X = np.ascontiguousarray(X, dtype=float)
        return out

    def evaluate(self, Z: np.ndarray, gradient: bool = True):
        """margin (N,), d margin / d zeta (N, 3), sin^2(beta - theta) (N, 3), its zeta-derivative (N, 3), reachable."""
        if self._kernels is None:
            return self.evaluate_numpy(Z, gradient)
        kinematics, _, w, b, _, _ = self._kernels
        n = self.X.shape[0]
        margin, dm, sin2, ds2, ok = np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(n, bool)
        kinematics(w, self.X, np.ascontiguousarray(Z, dtype=float), b, bool(gradient), margin, dm, sin2, ds2, ok)
        return margin, (dm if gradient else None), sin2, (ds2 if gradient else None), ok

    def deflected(self, Z: np.ndarray, gradient: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The margins (N, 2) of the statically deflected states under the design wrench and its opposite
        (:func:`pkm_sim.kinematics.deflected_margin`), and their zeta-gradients (N, 2, 3)."""
        n = self.X.shape[0]
        m, dm = np.empty((n, 2)), np.zeros((n, 2, 3))
        if self._kernels is None:
            o = self.opts
            for j in range(n):
                m[j] = K.deflected_margin(self.robot, self.X[j], Z[j], self.branches, o.design_stiffness, o.design_wrench)
            return m, dm  # no gradient without the compiled kernels: SLSQP then meets the floor by the starts alone
        _, deflected, w, b, kinv, wrench = self._kernels
        deflected(w, self.X, np.ascontiguousarray(Z, dtype=float), b, kinv, wrench,
                  np.asarray(self.robot.prismatic_active, dtype=bool), 1e-6, bool(gradient), m, dm)
        return m, dm

    def evaluate_numpy(self, Z: np.ndarray, gradient: bool = True):
        """:meth:`evaluate` by the readable vectorised functions of :mod:`pkm_sim.kinematics`."""
        r = self.robot
        ev = K.evaluate_grid(r, self.X, Z, self.branches, check_stroke=False)
        ok = ev.reachable
        margin = np.where(ok, np.abs(np.nan_to_num(ev.det_A_normalized)), -1.0)
        _, sin2, dsin2 = K.elbow_cosine(r, K.rho(r, self.X, Z, check_stroke=False))
        if not gradient:
            return margin, None, sin2, None, ok
        dm = np.zeros_like(Z)
        if np.any(ok):
            th, be = ev.theta[ok], ev.beta[ok]
            alpha = self.X[ok, 2:3]
            rows = K.normalized_A_rows(r, alpha, be)  # (M, 3, 3), eq. 7
            drows = K.normalized_A_rows_dbeta(r, alpha, be)
            dbeta = np.where(np.abs(np.sin(be - th)) > 1e-9, K.beta_rate_by_zeta(r, th, be), 0.0)
            sign = np.sign(ev.det_A_normalized[ok])
            out = np.empty((th.shape[0], 3))
            for i in range(3):
                Ri = rows.copy()
                Ri[:, i, :] = drows[:, i, :]
                out[:, i] = np.linalg.det(Ri) * dbeta[:, i]
            dm[ok] = sign[:, None] * out
        return margin, dm, sin2, dsin2, ok


def profile_kernels(robot: RobotDescription, branches, opts: OptimizerOptions) -> tuple | None:
    """(profile_kinematics, profile_deflected, a workspace, the branch signs, the actuators' compliance
    (6,), the design wrench (3,)) of :mod:`pkm_sim.compiled.profile`; None where numba cannot be imported."""
    try:
        from pkm_sim.compiled import profile as fast_profile
        from pkm_sim.compiled.layout import pack_params
    except ImportError:
        return None
    k_rot, k_lin = opts.design_stiffness
    kinv = np.r_[np.full(3, 1.0 / k_rot), np.where(robot.prismatic_active, 1.0 / k_lin, 0.0)]
    return (fast_profile.profile_kinematics, fast_profile.profile_deflected, pack_params(robot),
            np.asarray(branches, dtype=float), kinv, np.asarray(opts.design_wrench, dtype=float))
