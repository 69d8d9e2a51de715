"""The slider profile's basis (the package docstring): knots joined by the path's quintic, Legendre
bumps per move, the design matrix from coefficients to zeta and its rates, and :class:`ZetaProfile`."""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.polynomial import legendre as npleg

from ..trajectory import PosePath, quintic

__all__ = ["ZetaProfile", "path_moves", "bump_basis", "design"]


def path_moves(path: PosePath) -> list[tuple[float, float]]:
    """(start time, duration) in s of each move of the path (public attributes only)."""
    out = []
    t = path.start_time + float(path.holds[0])
    for k, d in enumerate(path.durations):
        out.append((t, float(d)))
        t += float(d) + float(path.holds[k + 1])
    return out


@functools.lru_cache(maxsize=8)
def _legendre_columns(n_bumps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Legendre-series coefficients (n_bumps, n_bumps), column m: P_m, dP_m/dx and d^2P_m/dx^2 (legder of
    the unit series; zero rows above the derivative's degree), read-only."""
    C = np.eye(n_bumps)
    D1 = np.zeros((n_bumps, n_bumps))
    D2 = np.zeros((n_bumps, n_bumps))
    for m in range(1, n_bumps):
        D1[:m, m] = npleg.legder(C[:m + 1, m], 1)
        if m >= 2:
            D2[:m - 1, m] = npleg.legder(C[:m + 1, m], 2)
    for a in (C, D1, D2):
        a.setflags(write=False)
    return C, D1, D2


def bump_basis(tau: np.ndarray, n_bumps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """64 (tau (1 - tau))^3 P_m(2 tau - 1), m < n_bumps, and its first two tau-derivatives, (N, n_bumps).
    The n_bumps polynomials are evaluated together (legval of a coefficient matrix: column by column the
    numbers of the series one at a time)."""
    w = tau * (1.0 - tau)
    wd = 1.0 - 2.0 * tau
    f = (64.0 * w**3)[:, None]
    fd = (192.0 * w**2 * wd)[:, None]
    fdd = (384.0 * w * wd**2 - 384.0 * w**2)[:, None]
    if n_bumps == 0:
        return np.empty((tau.size, 0)), np.empty((tau.size, 0)), np.empty((tau.size, 0))
    x = 2.0 * tau - 1.0
    C, D1, D2 = _legendre_columns(n_bumps)
    P = npleg.legval(x, C).T
    Pd = 2.0 * npleg.legval(x, D1).T
    Pdd = 4.0 * npleg.legval(x, D2).T
    return f * P, fd * P + f * Pd, fdd * P + 2.0 * fd * Pd + f * Pdd


def design(moves: list[tuple[float, float]], n_poses: int, n_bumps: int, k: np.ndarray, tau: np.ndarray):
    """Rows mapping the per-chain coefficients [knots (n_poses) | bumps (n_moves * n_bumps)] to
    zeta, zeta_d, zeta_dd at (move k, tau) samples: three (N, n_par) arrays (per m, s^-1, s^-2)."""
    n_par = n_poses + len(moves) * n_bumps
    N = tau.size
    Phi = np.zeros((N, n_par))
    Phid = np.zeros_like(Phi)
    Phidd = np.zeros_like(Phi)
    if not moves:
        Phi[:, 0] = 1.0
        return Phi, Phid, Phidd
    T = np.array([m[1] for m in moves])[k]
    s, ds, dds = quintic(tau)
    r = np.arange(N)
    Phi[r, k] = 1.0 - s
    Phi[r, k + 1] += s
    Phid[r, k] = -ds / T
    Phid[r, k + 1] += ds / T
    Phidd[r, k] = -dds / T**2
    Phidd[r, k + 1] += dds / T**2
    if n_bumps:
        B, Bd, Bdd = bump_basis(tau, n_bumps)
        cols = n_poses + k[:, None] * n_bumps + np.arange(n_bumps)[None, :]
        Phi[r[:, None], cols] = B
        Phid[r[:, None], cols] = Bd / T[:, None]
        Phidd[r[:, None], cols] = Bdd / T[:, None] ** 2
    return Phi, Phid, Phidd


@dataclass(frozen=True)
class ZetaProfile:
    """A rest-to-rest slider profile on a path's time base (see the module docstring).

    ``knots`` (n_poses, 3) m: zeta at each pose of the path (held during its hold);
    ``bumps`` (n_moves, n_bumps, 3) m: bump coefficients per move; locked chains are all 0.
    """

    moves: tuple[tuple[float, float], ...]  #: (start time s, duration s) per move
    knots: np.ndarray
    bumps: np.ndarray

    @property
    def n_bumps(self) -> int:
        return int(self.bumps.shape[1]) if self.bumps.ndim == 3 else 0

    def _locate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per time: move index k, tau in [0, 1], and the knot to hold outside the moves (-1 inside)."""
        t = np.asarray(t, dtype=float)
        if not self.moves:
            return np.zeros(t.shape, int), np.zeros(t.shape), np.zeros(t.shape, int)
        t0 = np.array([m[0] for m in self.moves])
        T = np.array([m[1] for m in self.moves])
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(self.moves) - 1)
        tau = (t - t0[k]) / T[k]
        hold = np.where(tau <= 0.0, k, np.where(tau >= 1.0, k + 1, -1))
        before = t < t0[0]
        hold = np.where(before, 0, hold)
        return k, np.clip(tau, 0.0, 1.0), hold

    def sample(self, ts: Sequence[float] | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised: zeta, zeta_d, zeta_dd (N, 3) (m, m/s, m/s^2) at the times ``ts`` (s)."""
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        if not np.all(np.isfinite(ts)):
            raise ValueError(f"parameter 't' has value {ts.tolist()!r}; valid: finite times (s)")
        n_poses = self.knots.shape[0]
        k, tau, hold = self._locate(ts)
        Phi, Phid, Phidd = design(list(self.moves), n_poses, self.n_bumps, k, tau)
        coef = np.concatenate([self.knots, self.bumps.reshape(-1, 3)], axis=0)
        Z, Zd, Zdd = Phi @ coef, Phid @ coef, Phidd @ coef
        h = hold >= 0
        Z[h] = self.knots[hold[h]]  # exactly the knot during holds (no rounding of s(0), s(1))
        Zd[h] = 0.0
        Zdd[h] = 0.0
        return Z, Zd, Zdd

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """zeta, zeta_d, zeta_dd (3,) each (m, m/s, m/s^2) at time ``t`` (s)."""
        Z, Zd, Zdd = self.sample([t])
        return Z[0], Zd[0], Zdd[0]
