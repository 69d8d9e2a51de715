"""The closed loop in compiled code: the compiled twin of the controller's PID (:func:`pid_update`)
and N independent closed-loop simulations (:func:`batch_kernel`, run on all cores by :func:`run_batch`:
a gain sweep, a path sweep), each started from the consistent state a
:class:`~pkm_sim.compiled.stepper.CompiledStepper` makes.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .jit import JIT, JIT_INLINE, njit
from .layout import P_LOCK, Q_ALPHA, Q_X, Q_Y, S0, ST_Q, ST_QD, W_SIZE, as_robot
from .numerics import wrap_angle
from .step import step_kernel
from .stepper import CompiledStepper

__all__ = ["ANTIWINDUP_CODE", "pid_update", "batch_kernel", "BatchResult", "run_batch"]


#: The ``antiwindup`` argument of :func:`pid_update` for each anti-windup strategy of
#: :data:`pkm_control.pid.ANTIWINDUP_STRATEGIES` (:func:`batch_kernel` takes "none" and "conditional_integration").
ANTIWINDUP_CODE = {"none": 0, "back_calculation": 1, "conditional_integration": 2}


@njit(**JIT_INLINE)
def pid_update(p, i, d, e, r, u_min, u_max, antiwindup, dt, i_term, i_min=-math.inf, i_max=math.inf, tt_inv=0.0,
               deadband=0.0):
    """Compiled twin of :meth:`pkm_control.pid.VectorPid.compute` for one channel, given the derivative
    signal ``r`` (the error rate, filtered by the caller where the channel has a filter):
    ``u = clip(p e + i_term + d r, u_min, u_max)``, then the integral update (``antiwindup`` 0 none:
    ``i_term += dt i e``; 1 back-calculation: ``+= dt (i e + (u - u_unsat) tt_inv)`` where i != 0; 2
    conditional integration: ``+= dt i e`` unless saturated and ``e u_unsat > 0``), none where
    |e| < ``deadband``, then clamped to [i_min, i_max].  Returns ``(u, i_term, saturated)`` (command
    units, as the gains)."""
    u_unsat = p * e + i_term + d * r
    u = min(max(u_unsat, u_min), u_max)
    sat = u != u_unsat
    if antiwindup == 1:
        inc = dt * (i * e + ((u - u_unsat) * tt_inv if i != 0.0 else 0.0))
    elif antiwindup == 2 and sat and e * u_unsat > 0.0:
        inc = 0.0
    else:
        inc = dt * i * e
    if abs(e) < deadband:
        inc = 0.0
    return u, min(max(i_term + inc, i_min), i_max), sat


@njit(**JIT)
def batch_kernel(ws, sp_pos, sp_vel, sp_idx, gains, ff, ff_idx, wrench, desired, lim, aw, dt, record_every,
                  poses, err_xy, err_alpha, status, steps_done, n_first, n_stop):
    """Closed-loop simulations n_first .. n_stop - 1 (rows of ws), without the GIL so that
    threads run them in parallel: per control
    period the PID of :class:`pkm_control.Controller` (:func:`pid_update` on the wrapped
    rotary error and the velocity error, anti-windup ``aw`` 0 none / 2 conditional
    integration, total clamped to ``lim``) plus the feed-forward row, then one :func:`step_kernel`.  Pose errors (max
    over time of |(x, y) - desired| in m and |alpha - desired| in rad) at t_1 .. t_K."""
    n_k = sp_pos.shape[1]
    for n in range(n_first, n_stop):
        w = ws[n]
        s = sp_idx[n]
        fi = ff_idx[n]
        i_term = np.zeros(6)
        effort = np.zeros(6)
        wr = np.zeros(3)
        exy = 0.0
        eal = 0.0
        st = 0
        k_done = 0
        for k in range(n_k):
            # errors at t_k (actuator order: theta_i at q[3i+1], zeta_i at q[3i])
            for j in range(6):
                iq = 3 * j + 1 if j < 3 else 3 * (j - 3)
                locked = j >= 3 and w[P_LOCK + j - 3] != 0.0
                e = sp_pos[s, k, j] - w[S0 + ST_Q + iq]
                if j < 3 and (e > math.pi or e <= -math.pi):
                    e = wrap_angle(e)
                ed = sp_vel[s, k, j] - w[S0 + ST_QD + iq]
                if locked:
                    e = 0.0
                    ed = 0.0
                f = ff[fi, k, j] if ff.shape[0] > 0 else 0.0
                u, i_term[j], _ = pid_update(gains[n, j, 0], gains[n, j, 1], gains[n, j, 2], e, ed, -lim[j] - f,
                                             lim[j] - f, aw, dt, i_term[j])
                total = min(max(u + f, -lim[j]), lim[j])
                effort[j] = 0.0 if locked else total
            for j in range(3):
                wr[j] = wrench[k, j] if wrench.shape[0] > 0 else 0.0
            st = step_kernel(w, effort, wr)
            if st != 0:
                break
            k_done = k + 1
            if desired.shape[0] > 0:  # platform pose error at t_{k+1}
                dx = w[S0 + ST_Q + Q_X] - desired[s, k + 1, 0]
                dy = w[S0 + ST_Q + Q_Y] - desired[s, k + 1, 1]
                exy = max(exy, math.sqrt(dx * dx + dy * dy))
                eal = max(eal, abs(w[S0 + ST_Q + Q_ALPHA] - desired[s, k + 1, 2]))
            if record_every > 0 and (k + 1) % record_every == 0:
                m = (k + 1) // record_every
                for j in range(3):
                    poses[n, m, j] = w[S0 + ST_Q + 9 + j]
        status[n] = st
        steps_done[n] = k_done
        err_xy[n] = exy
        err_alpha[n] = eal


@dataclass
class BatchResult:
    """Result of :func:`run_batch` for N simulations.

    ``status`` (N,) 0 ok, else the :data:`~pkm_sim.compiled.layout.STATUS_TEXT` code of the failed step;
    ``steps`` (N,) periods completed; ``final_q``, ``final_qd`` (N, 12);
    ``max_position_error`` (N,) m and ``max_alpha_error`` (N,) rad: max over t_1..t_K of
    the platform pose error against ``desired_pose`` (NaN without it); ``poses``
    (N, K // record_every + 1, 3) or None; ``wall_time`` s; ``simulations_per_second``;
    ``steps_per_second`` (control periods of all simulations per wall second).
    """

    status: np.ndarray
    steps: np.ndarray
    final_q: np.ndarray
    final_qd: np.ndarray
    max_position_error: np.ndarray
    max_alpha_error: np.ndarray
    poses: np.ndarray | None
    wall_time: float
    simulations_per_second: float
    steps_per_second: float


def run_batch(
    robot: Any, q0: Any, qd0: Any, setpoint_position: Any, setpoint_velocity: Any, gains: Any, *,
    setpoint_index: Any = None, feedforward: Any = None, feedforward_index: Any = None,
    wrench: Any = None, desired_pose: Any = None, integrator: str = "kkt_rk4", dt: float = 2e-4,
    substeps: int = 1, antiwindup: str = "conditional_integration", effort_limits: Any = None,
    record_every: int = 0, threads: int | None = None, **options,
) -> BatchResult:
    """Run N independent closed-loop simulations (a gain sweep, a path sweep) on all cores.

    Each simulation starts at its consistent state ``q0``, ``qd0`` ((12,) shared or (N, 12))
    and runs K control periods of ``dt`` (s): the controller of :class:`pkm_control.Controller`
    (PID per actuator on the wrapped position error and the velocity error, anti-windup
    ``"conditional_integration"`` or ``"none"``, no PID clamps, total clamped to
    ``effort_limits`` (default the robot's), locked sliders 0) plus an optional
    feed-forward, then one :class:`CompiledStepper` period (``integrator``, ``substeps``).

    ``setpoint_position`` / ``setpoint_velocity``: (K, 6) or (S, K, 6) actuator order
    (rad, m; rad/s, m/s) at t_0 .. t_{K-1}; ``setpoint_index`` (N,) picks the set of each
    simulation (default all 0).  ``gains`` (N, 6, 3): [P, I, D] per actuator (N m/rad,
    N m/(rad s), N m s/rad rotary; N/m, N/(m s), N s/m linear), or (6, 3) shared.
    ``feedforward`` (K, 6) or (F, K, 6) efforts (N m, N) with ``feedforward_index``;
    ``wrench`` (K, 3) [Fx, Fy, Mz] (N, N, N m) per period; ``desired_pose`` (K + 1, 3) or
    (S, K + 1, 3) for the error statistics; ``record_every`` > 0 stores the pose every
    that many periods.  ``threads``: worker threads (default all cores).

    The N simulations are split into ``threads`` contiguous slices (default: the number of
    CPUs) run by Python threads; the compiled kernel releases the GIL, so they run on all
    cores.  The result carries the throughput.
    """
    r = as_robot(robot)
    if antiwindup not in ("none", "conditional_integration"):
        raise ValueError(f"antiwindup: expected 'none' or 'conditional_integration', got {antiwindup!r}")
    sp = np.ascontiguousarray(setpoint_position, dtype=float)
    sv = np.ascontiguousarray(setpoint_velocity, dtype=float)
    if sp.ndim == 2:
        sp = sp[None]
    if sv.ndim == 2:
        sv = sv[None]
    if sp.ndim != 3 or sp.shape[2] != 6 or sv.shape != sp.shape:
        raise ValueError(f"setpoint_position/velocity: expected (K, 6) or (S, K, 6) of equal shapes, got "
                         f"{np.shape(setpoint_position)} and {np.shape(setpoint_velocity)}")
    n_set, n_k = sp.shape[0], sp.shape[1]
    g = np.ascontiguousarray(gains, dtype=float)
    if g.ndim == 2:
        g = g[None]
    if g.ndim != 3 or g.shape[1:] != (6, 3):
        raise ValueError(f"gains: expected (6, 3) or (N, 6, 3) [P, I, D] per actuator, got {np.shape(gains)}")
    q0 = np.asarray(q0, dtype=float)
    qd0 = np.asarray(qd0, dtype=float)
    n = max(g.shape[0], q0.shape[0] if q0.ndim == 2 else 1,
            np.size(setpoint_index) if setpoint_index is not None else 1)
    g = np.ascontiguousarray(np.broadcast_to(g, (n, 6, 3)))
    q0 = np.broadcast_to(q0, (n, 12))
    qd0 = np.broadcast_to(qd0, (n, 12))
    sidx = np.zeros(n, dtype=np.int64) if setpoint_index is None else np.asarray(setpoint_index, dtype=np.int64)
    if sidx.shape != (n,) or np.any(sidx < 0) or np.any(sidx >= n_set):
        raise ValueError(f"setpoint_index: expected (N,) = ({n},) integers in [0, {n_set}), got {sidx}")
    if feedforward is None:
        ff = np.zeros((0, n_k, 6))
        fidx = np.zeros(n, dtype=np.int64)
    else:
        ff = np.ascontiguousarray(feedforward, dtype=float)
        if ff.ndim == 2:
            ff = ff[None]
        if ff.ndim != 3 or ff.shape[1:] != (n_k, 6):
            raise ValueError(f"feedforward: expected (K, 6) or (F, K, 6) with K = {n_k}, got {np.shape(feedforward)}")
        fidx = np.zeros(n, dtype=np.int64) if feedforward_index is None else np.asarray(feedforward_index, dtype=np.int64)
        if fidx.shape != (n,) or np.any(fidx < 0) or np.any(fidx >= ff.shape[0]):
            raise ValueError(f"feedforward_index: expected (N,) integers in [0, {ff.shape[0]}), got {fidx}")
    wr = np.zeros((0, 3)) if wrench is None else np.ascontiguousarray(wrench, dtype=float)
    if wr.shape[0] and wr.shape != (n_k, 3):
        raise ValueError(f"wrench: expected (K, 3) = ({n_k}, 3), got {wr.shape}")
    if desired_pose is None:
        des = np.zeros((0, n_k + 1, 3))
    else:
        des = np.ascontiguousarray(desired_pose, dtype=float)
        if des.ndim == 2:
            des = des[None]
        if des.shape != (n_set, n_k + 1, 3):
            raise ValueError(f"desired_pose: expected (K + 1, 3) or (S, K + 1, 3) with K = {n_k}, got {np.shape(desired_pose)}")
    lim = np.asarray(r.effort_limits if effort_limits is None else effort_limits, dtype=float)
    if lim.shape != (6,) or np.any(~(lim > 0)):
        raise ValueError(f"effort_limits: expected 6 values > 0 (N m, N), got {lim}")
    if not all(np.isfinite(a).all() for a in (sp, sv, g, q0, qd0, ff, wr, des)):
        raise ValueError("run_batch: all inputs must be finite")
    proto = CompiledStepper(r, integrator, dt, substeps, **options)
    ws = np.empty((n, W_SIZE))
    for j in range(n):  # consistent initial states: qdd, lam and the BDF2 history as reset() makes them
        proto.reset(q0[j], qd0[j])
        ws[j] = proto.workspace()
    rec = int(record_every)
    poses = np.zeros((n, n_k // rec + 1, 3) if rec > 0 else (n, 0, 3))
    if rec > 0:
        poses[:, 0] = q0[:, 9:12]
    err_xy = np.zeros(n)
    err_al = np.zeros(n)
    status = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    n_thr = max(1, min(n, int(threads) if threads is not None else (os.cpu_count() or 1)))
    bounds = np.linspace(0, n, n_thr + 1).astype(int)
    args = (ws, sp, sv, sidx, g, ff, fidx, wr, des, lim, ANTIWINDUP_CODE[antiwindup], float(dt), rec,
            poses, err_xy, err_al, status, steps)
    t0 = time.perf_counter()
    if n_thr == 1:
        batch_kernel(*args, 0, n)
    else:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(max_workers=n_thr) as pool:
            for f in [pool.submit(batch_kernel, *args, int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]:
                f.result()
    wall = time.perf_counter() - t0
    if desired_pose is None:
        err_xy[:] = np.nan
        err_al[:] = np.nan
    return BatchResult(
        status=status, steps=steps, final_q=ws[:, S0 + ST_Q:S0 + ST_Q + 12].copy(),
        final_qd=ws[:, S0 + ST_QD:S0 + ST_QD + 12].copy(), max_position_error=err_xy, max_alpha_error=err_al,
        poses=poses if rec > 0 else None, wall_time=wall, simulations_per_second=n / wall if wall > 0 else math.inf,
        steps_per_second=float(steps.sum()) / wall if wall > 0 else math.inf,
    )
