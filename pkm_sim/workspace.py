"""Workspace map: how much of a planar workspace slice is type-II free, at zeta = 0 and at the
best stroke position of each pose (beyond the paper).

On a grid of platform positions (x, y) (m) at a fixed orientation alpha (rad), for the
robot's working mode (IK branches), every pose gets

* its type-II margin ``|det(A)| / (l3^3 h)`` at zeta = 0 (the 3RRR's only choice), and
* the largest margin over a grid of slider positions of the active chains (the redundant
  robot's best choice for that pose, "best stroke position"), with the zeta that attains it.

A pose is *type-II free* when it is reachable and its margin is at least ``threshold``
(default :data:`pkm_sim.kinematics.TYPE2_THRESHOLD` = 0.05, the value the rest of the project
uses to call a state "near type II"; det(A)/(l3^3 h) is about 1.4 at the paper's start pose).

Why the maximisation over zeta is cheap and exact on the zeta grid: row i of A (eq. 7) depends
on the pose and on beta_i only, and beta_i depends on zeta_i only (each chain closes on its own,
eq. 1-5).  So det(A) for every combination of per-chain zeta values is the triple product of
per-chain rows evaluated once per zeta value: ``kinematics.evaluate_grid`` is called with every
active chain at the same grid value (n_zeta calls' worth of poses in one vectorised call), and
the n_zeta^n_active combinations are formed by broadcasting (a loop over the first chain's zeta
values only, never over poses).  Default sizes: 61 x 61 poses (12 mm step) and 13 zeta values
per active chain (13^3 = 2197 combinations for the 3PRRR).

With the default threshold most of the zeta = 0 slice is already type-II free (the locus
is a thin curve); the gain of redundancy shows more in the reach (``n_reachable_any``), in the
margin level (``median_*``) and at larger thresholds (``stats["fraction_by_threshold"]``,
:meth:`WorkspaceMap.fractions`).

Only the det measure is separable this way; the map always uses ``measure="det"``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from . import kinematics as K
from .robot import PAPER_START, RobotDescription, load_robot

__all__ = [
    "DEFAULT_ALPHA", "DEFAULT_EXTENT", "DEFAULT_N_GRID", "DEFAULT_N_ZETA", "REPORT_THRESHOLDS",
    "WorkspaceMap", "workspace_map", "zeta_values",
]

#: rad, default orientation of the slice: the start orientation of the paper's path (25 deg).
DEFAULT_ALPHA = PAPER_START[2]
#: m, default half-width of the square (x, y) grid centred on the base centre.  It covers the
#: union of the reachable sets over the stroke (|x|, |y| <= 0.35 m for Table 1 at alpha = 25 deg).
DEFAULT_EXTENT = 0.36
#: default number of grid points per axis (odd, so that x = 0 and y = 0 are on the grid).
DEFAULT_N_GRID = 61
#: unit-free margins at which :func:`workspace_map` also reports the fractions (``stats``).
REPORT_THRESHOLDS = (0.05, 0.1, 0.2, 0.5)
#: default number of zeta values per active chain (odd, so that zeta = 0 is one of them).
DEFAULT_N_ZETA = 13


def zeta_values(robot: RobotDescription, n_zeta: int = DEFAULT_N_ZETA) -> np.ndarray:
    """The stroke grid (m): ``n_zeta`` values evenly spread over [-stroke/2, stroke/2], plus 0 if
    ``n_zeta`` is even (so that the best-zeta map can never be worse than the zeta = 0 map)."""
    if isinstance(n_zeta, bool) or not isinstance(n_zeta, (int, np.integer)) or n_zeta < 1 or n_zeta > 201:
        raise ValueError(f"n_zeta: expected an integer in [1, 201] (zeta values per active chain), got {n_zeta!r}")
    half = 0.5 * robot.stroke
    v = half * np.linspace(-1.0, 1.0, int(n_zeta)) if n_zeta > 1 else np.zeros(1)
    v[np.abs(v) < 1e-12 * max(half, 1e-300)] = 0.0  # the middle of an odd grid, exactly
    if not np.any(v == 0.0):
        v = np.sort(np.append(v, 0.0))
    return v


@dataclass(frozen=True)
class WorkspaceMap:
    """Result of :func:`workspace_map`.  2-D arrays have shape (len(y), len(x)) (meshgrid order,
    ready for ``contourf(x, y, ...)``); NaN where the pose is unreachable."""

    robot: str  #: robot name
    alpha: float  #: rad, orientation of the slice
    threshold: float  #: unit-free type-II margin threshold of "type-II free"
    leg_reach_threshold: float  #: unit-free; a zeta choice counts only if min |sin(beta - theta)| >= this
    branches: tuple[int, int, int]
    x: np.ndarray  #: (nx,) m
    y: np.ndarray  #: (ny,) m
    zeta_grid: np.ndarray  #: (n_zeta,) m, values tried for each active chain
    det0: np.ndarray  #: det(A)/(l3^3 h) at zeta = 0 (signed)
    margin0: np.ndarray  #: type-II margin at zeta = 0
    reachable0: np.ndarray  #: bool, reachable at zeta = 0
    best_margin: np.ndarray  #: max over the zeta grid of the margin (admissible choices only)
    best_det: np.ndarray  #: signed det(A)/(l3^3 h) at the best zeta
    best_zeta: np.ndarray  #: (ny, nx, 3) m, the maximiser (NaN where no admissible choice)
    reachable_any: np.ndarray  #: bool, some zeta on the grid reaches the pose (admissibly)
    free0: np.ndarray  #: bool, reachable0 and margin0 >= threshold
    free_best: np.ndarray  #: bool, reachable_any and best_margin >= threshold
    n_poses: int  #: grid points
    n_reachable0: int  #: poses reachable at zeta = 0
    n_reachable_any: int  #: poses reachable for some zeta of the grid
    n_free0: int
    n_free_best: int
    n_free_best_in_reachable0: int  #: poses reachable at zeta = 0 that are free at their best zeta
    stats: dict = field(default_factory=dict)  #: the fractions below as a plain dict (JSON-ready)

    @property
    def fraction_free_zeta0(self) -> float:
        """Fraction of the poses reachable at zeta = 0 that are type-II free at zeta = 0."""
        return self.n_free0 / self.n_reachable0 if self.n_reachable0 else 0.0

    @property
    def fraction_free_best(self) -> float:
        """Fraction of the same poses (reachable at zeta = 0) that are type-II free at their best zeta:
        same denominator as :attr:`fraction_free_zeta0`, so the two compare directly."""
        return self.n_free_best_in_reachable0 / self.n_reachable0 if self.n_reachable0 else 0.0

    def fractions(self, threshold: float) -> tuple[float, float]:
        """(free at zeta = 0, free at the best zeta) as fractions of the poses reachable at zeta = 0,
        for another unit-free ``threshold`` on the margin (the maps do not depend on it)."""
        thr = _check_positive("threshold", threshold, "a finite type-II margin >= 0 (unit-free)")
        if not self.n_reachable0:
            return 0.0, 0.0
        r0 = self.reachable0
        return float(np.mean(self.margin0[r0] >= thr)), float(np.mean(self.best_margin[r0] >= thr))

    @property
    def fraction_free_best_any(self) -> float:
        """Fraction of the poses reachable for some zeta that are type-II free at their best zeta."""
        return self.n_free_best / self.n_reachable_any if self.n_reachable_any else 0.0


def _check_positive(name: str, value, valid: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(value)) or float(value) < 0.0:
        raise ValueError(f"{name}: expected {valid}, got {value!r}")
    return float(value)


def workspace_map(
    robot: RobotDescription | str,
    alpha: float = DEFAULT_ALPHA,
    *,
    x: Sequence[float] | np.ndarray | None = None,
    y: Sequence[float] | np.ndarray | None = None,
    extent: float = DEFAULT_EXTENT,
    n_grid: int = DEFAULT_N_GRID,
    n_zeta: int = DEFAULT_N_ZETA,
    threshold: float = K.TYPE2_THRESHOLD,
    leg_reach_threshold: float = 0.0,
    branches: Sequence[int] | None = None,
) -> WorkspaceMap:
    """Type-II-free workspace slice at orientation ``alpha`` (rad), at zeta = 0 and at the best zeta.

    Parameters
    ----------
    robot:
        a :class:`~pkm_sim.robot.RobotDescription` or a bundled name (``"3prrr"``).
    alpha:
        rad, platform orientation of the slice (default 25 deg, the paper path's start).
    x, y:
        m, grid coordinates; default ``n_grid`` values in [-extent, extent] each.
    extent:
        m, half-width of the default square grid (default 0.36 m).
    n_grid:
        points per axis of the default grid (default 61).
    n_zeta:
        zeta values per active chain, spread over the whole stroke (default 13; 0 always included).
    threshold:
        unit-free type-II margin |det(A)|/(l3^3 h) at or above which a pose is "type-II free"
        (default 0.05).
    leg_reach_threshold:
        unit-free; a zeta choice is admissible only if min_i |sin(beta_i - theta_i)| >= this
        (default 0: every reachable choice counts; e.g. 0.05 keeps the legs off their reach limit).
    branches:
        IK working mode (+1/-1 per chain), default the robot's.

    Returns a :class:`WorkspaceMap` with the maps (for a figure) and the counts/fractions
    (``stats``, JSON-ready).  Locked chains stay at zeta = 0, so for the 3RRR the best map equals
    the zeta = 0 map.
    """
    robot = load_robot(robot)
    alpha = float(alpha)
    if not math.isfinite(alpha):
        raise ValueError(f"alpha: expected a finite orientation (rad), got {alpha!r}")
    thr = _check_positive("threshold", threshold, "a finite type-II margin >= 0 (unit-free)")
    thr1 = _check_positive("leg_reach_threshold", leg_reach_threshold, "a finite number in [0, 1] (unit-free)")
    if thr1 > 1.0:
        raise ValueError(f"leg_reach_threshold: expected a finite number in [0, 1] (unit-free), got {leg_reach_threshold!r}")
    if x is None or y is None:
        ext = _check_positive("extent", extent, "a finite half-width > 0 (m)")
        if ext == 0.0:
            raise ValueError(f"extent: expected a finite half-width > 0 (m), got {extent!r}")
        if isinstance(n_grid, bool) or not isinstance(n_grid, (int, np.integer)) or not 2 <= n_grid <= 1001:
            raise ValueError(f"n_grid: expected an integer in [2, 1001] (points per axis), got {n_grid!r}")
        g = np.linspace(-ext, ext, int(n_grid))
    xs = np.asarray(x if x is not None else g, dtype=float).ravel()
    ys = np.asarray(y if y is not None else g, dtype=float).ravel()
    for name, arr in (("x", xs), ("y", ys)):
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: expected a non-empty array of finite positions (m), got {arr.tolist()!r}")
    s = tuple(int(v) for v in (robot.default_branches if branches is None else branches))
    if len(s) != 3 or any(v not in (1, -1) for v in s):
        raise ValueError(f"branches: expected three signs, each +1 or -1 (one per chain), got {branches!r}")

    XX, YY = np.meshgrid(xs, ys)
    shape = XX.shape
    poses = np.column_stack([XX.ravel(), YY.ravel(), np.full(XX.size, alpha)])
    n = poses.shape[0]
    active = np.asarray(robot.prismatic_active, dtype=bool)
    zv = zeta_values(robot, n_zeta) if active.any() else np.zeros(1)
    nz = zv.size

    # One vectorised IK call for every (pose, zeta value), all active chains at the same value:
    # chain i's beta and reachability depend on zeta_i only (see the module docstring).
    zrow = np.outer(zv, active.astype(float))  # (nz, 3); locked chains at 0
    P = np.repeat(poses, nz, axis=0)
    Z = np.tile(zrow, (n, 1))
    ev = K.evaluate_grid(robot, P, Z, s)
    disc = ev.discriminant.reshape(n, nz, 3)
    ok = disc >= 0.0  # per chain
    # |sin(beta - theta)| = sqrt(disc) / (2 l2 l3) (law of cosines), per chain, valid where ok
    sin1 = np.sqrt(np.maximum(disc, 0.0)) / (2.0 * robot.l2 * robot.l3)
    adm = ok & (sin1 >= thr1)
    # beta per chain from a NaN-free evaluation: the IK of each chain alone (reachable chains only)
    beta = _chain_betas(robot, P, Z, s, ev).reshape(n, nz, 3)
    rows = K.normalized_A_rows(robot, poses[:, None, 2:3], beta)  # (n, nz, 3 chains, 3), det = det(A) / (l3^3 h)

    # zeta = 0 column index in zv
    i0 = int(np.flatnonzero(zv == 0.0)[0])
    # per chain: the zeta-value indices it may use (locked chains: only zeta = 0)
    idx = [np.arange(nz) if active[i] else np.array([i0]) for i in range(3)]
    r1 = rows[:, idx[0], 0]  # (n, n1, 3)
    r2 = rows[:, idx[1], 1]
    r3 = rows[:, idx[2], 2]
    a1, a2, a3 = adm[:, idx[0], 0], adm[:, idx[1], 1], adm[:, idx[2], 2]
    cross = np.cross(r2[:, :, None, :], r3[:, None, :, :])  # (n, n2, n3, 3)
    ok23 = a2[:, :, None] & a3[:, None, :]
    best = np.full(n, -np.inf)
    best_det = np.full(n, np.nan)
    best_idx = np.zeros((n, 3), dtype=int)
    n2, n3 = len(idx[1]), len(idx[2])
    for k in range(len(idx[0])):  # loop over chain 1's zeta values, vectorised over poses and chains 2-3
        d = np.einsum("nj,nbcj->nbc", r1[:, k], cross)
        m = np.where(ok23 & a1[:, k, None, None], np.abs(np.nan_to_num(d, nan=0.0)), -np.inf)
        flat = m.reshape(n, -1)
        j = np.argmax(flat, axis=1)
        v = flat[np.arange(n), j]
        better = v > best
        best = np.where(better, v, best)
        bj, cj = np.unravel_index(j, (n2, n3))
        best_det = np.where(better, d.reshape(n, -1)[np.arange(n), j], best_det)
        best_idx[better] = np.column_stack([np.full(n, k), bj, cj])[better]
    reach_any = np.isfinite(best)
    best_zeta = np.full((n, 3), np.nan)
    for i in range(3):
        best_zeta[:, i] = np.where(reach_any, zv[idx[i][best_idx[:, i]]] * active[i], np.nan)
    best_margin = np.where(reach_any, best, np.nan)
    best_det = np.where(reach_any, best_det, np.nan)

    # zeta = 0: straight from evaluate_grid (independent of the separable evaluation above)
    ev0 = K.evaluate_grid(robot, poses, np.zeros(3), s)
    adm0 = ev0.reachable & np.all(np.sqrt(np.maximum(ev0.discriminant, 0.0)) / (2.0 * robot.l2 * robot.l3) >= thr1, axis=-1)
    margin0 = np.where(adm0, ev0.type2_margin, np.nan)
    det0 = np.where(adm0, ev0.det_A_normalized, np.nan)
    free0 = adm0 & (np.nan_to_num(margin0, nan=-1.0) >= thr)
    free_best = reach_any & (np.nan_to_num(best_margin, nan=-1.0) >= thr)

    n_r0 = int(adm0.sum())
    n_ra = int(reach_any.sum())
    n_f0 = int(free0.sum())
    n_fb = int(free_best.sum())
    n_fb0 = int((free_best & adm0).sum())
    stats = {
        "robot": robot.name, "alpha_rad": alpha, "threshold": thr, "leg_reach_threshold": thr1,
        "n_poses": n, "n_zeta_per_chain": int(nz), "n_zeta_combinations": int(len(idx[0]) * n2 * n3),
        "n_reachable_zeta0": n_r0, "n_reachable_any_zeta": n_ra,
        "n_free_zeta0": n_f0, "n_free_best_zeta": n_fb,
        "fraction_free_zeta0": n_f0 / n_r0 if n_r0 else 0.0,
        "fraction_free_best_zeta": n_fb0 / n_r0 if n_r0 else 0.0,
        "fraction_free_best_zeta_any_reachable": n_fb / n_ra if n_ra else 0.0,
        "median_margin_zeta0": float(np.median(margin0[adm0])) if n_r0 else float("nan"),
        "median_best_margin": float(np.median(best_margin[reach_any])) if n_ra else float("nan"),
        "grid_step_m": [float(xs[1] - xs[0]) if xs.size > 1 else 0.0, float(ys[1] - ys[0]) if ys.size > 1 else 0.0],
    }
    out = WorkspaceMap(
        robot=robot.name, alpha=alpha, threshold=thr, leg_reach_threshold=thr1, branches=s, x=xs, y=ys, zeta_grid=zv,
        det0=det0.reshape(shape), margin0=margin0.reshape(shape), reachable0=adm0.reshape(shape),
        best_margin=best_margin.reshape(shape), best_det=best_det.reshape(shape),
        best_zeta=best_zeta.reshape(shape + (3,)), reachable_any=reach_any.reshape(shape),
        free0=free0.reshape(shape), free_best=free_best.reshape(shape),
        n_poses=n, n_reachable0=n_r0, n_reachable_any=n_ra, n_free0=n_f0, n_free_best=n_fb,
        n_free_best_in_reachable0=n_fb0, stats=stats,
    )
    stats["fraction_by_threshold"] = {
        f"{t:g}": dict(zip(("zeta0", "best_zeta"), out.fractions(t))) for t in REPORT_THRESHOLDS
    }
    return out


def _chain_betas(robot: RobotDescription, P: np.ndarray, Z: np.ndarray, s, ev: K.GridEvaluation) -> np.ndarray:
    """beta (N, 3) rad per chain, NaN only where that chain itself does not close.

    ``evaluate_grid`` blanks a whole pose when any chain fails, but a chain that closes still
    has a valid beta there, which matters when another zeta value of the failing chain closes
    it.  For those poses eq. 2-5 are re-solved per chain with the vectorised cores of
    ``inverse_kinematics`` (``rho``, ``ik_coefficients``, ``theta_eq4``, ``beta_eq5``; docs/model.md, items 1-2).
    """
    beta = ev.beta.copy()
    ok = ev.discriminant >= 0.0
    partial = ~ev.reachable & np.any(ok, axis=1)
    if np.any(partial):
        r = K.rho(robot, P[partial], Z[partial], check_stroke=False)  # (M, 3, 2)
        e1, e2, e3 = K.ik_coefficients(robot, r)
        d = ev.discriminant[partial]
        th = K.theta_eq4(e1, e2, e3, np.maximum(d, 0.0), np.asarray(s, dtype=float))
        beta[partial] = np.where(ok[partial], K.beta_eq5(robot, r, th), np.nan)
    return beta
