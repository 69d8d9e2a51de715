"""One control period as one compiled call, and the load of a state.

:func:`step_kernel` runs ``substeps`` RK4 steps of the index-1 KKT form (each followed by the
projection onto ``g = 0`` and ``G qd = 0``) or ``substeps`` BDF1/BDF2 steps of the index-3 DAE,
reading and writing a preallocated workspace: no allocation and no Python in the hot loop.
:func:`jit_kernels` gives :class:`~pkm_sim.compiled.stepper.CompiledStepper` their numba entry points.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .layout import (
    C_DT, C_HSHIFT, C_METHOD, C_SUB, P_CG, P_LOCK, P_SG, Q_ZETA, S0, ST_DETA, ST_FLAST, ST_ITERS, ST_LAM, ST_MEMQ,
    ST_MEMQD, ST_NMEM, ST_Q, ST_QD, ST_QDD, ST_RESG, ST_RESV, ST_SIZE, ST_STATUS, ST_T, ST_TYPE1,
    TRIG_COS_ALPHA_GAMMA, TRIG_COS_BETA, TRIG_COS_THETA, TRIG_SIN_ALPHA_GAMMA, TRIG_SIN_BETA, TRIG_SIN_THETA,
    TRIG_SIZE, W_BK, W_CV, W_G, W_SIZE, W_TAU, W_TRIG, W_VALID,
)
from .jit import JIT, njit, numba
from .integrators import bdf_substep, rk4_substep, shift_history, state_kkt
from .solve import factor_mass_kkt, set_forces
from .terms import constraint_times, normalized_det, type1_of_chain

__all__ = ["step_kernel", "step_out_kernel", "load_kernel", "jit_kernels"]


@njit(**JIT)
def _finish(w):
    """Outputs of the state whose terms (at its q) are in w: det(A)/(l3^3 h) (:func:`normalized_det`),
    the type-I indicator (:func:`type1_of_chain`), max |g| and max |G qd| (the lock rows zeta_i = 0
    included)."""
    t0, t1, t2 = W_TRIG, W_TRIG + TRIG_SIZE, W_TRIG + 2 * TRIG_SIZE  # the three chains' trig
    w[S0 + ST_DETA] = normalized_det(
        w[t0 + TRIG_COS_BETA], w[t0 + TRIG_SIN_BETA],
        w[t0 + TRIG_COS_BETA] * w[t0 + TRIG_COS_ALPHA_GAMMA] + w[t0 + TRIG_SIN_BETA] * w[t0 + TRIG_SIN_ALPHA_GAMMA],
        w[t1 + TRIG_COS_BETA], w[t1 + TRIG_SIN_BETA],
        w[t1 + TRIG_COS_BETA] * w[t1 + TRIG_COS_ALPHA_GAMMA] + w[t1 + TRIG_SIN_BETA] * w[t1 + TRIG_SIN_ALPHA_GAMMA],
        w[t2 + TRIG_COS_BETA], w[t2 + TRIG_SIN_BETA],
        w[t2 + TRIG_COS_BETA] * w[t2 + TRIG_COS_ALPHA_GAMMA] + w[t2 + TRIG_SIN_BETA] * w[t2 + TRIG_SIN_ALPHA_GAMMA])
    r = 1e300
    for i in range(3):
        o = W_TRIG + TRIG_SIZE * i
        cb = w[o + TRIG_COS_BETA]
        sb = w[o + TRIG_SIN_BETA]
        sbt = sb * w[o + TRIG_COS_THETA] - cb * w[o + TRIG_SIN_THETA]  # sin(beta_i - theta_i)
        cbg = cb * w[P_CG + i] + sb * w[P_SG + i]  # cos(beta_i - gamma_i)
        s = type1_of_chain(w, i, sbt, cbg)
        if s < r:
            r = s
    w[S0 + ST_TYPE1] = r
    res = 0.0
    for k in range(6):
        v = abs(w[W_G + k])
        if v > res:
            res = v
    constraint_times(w, S0 + ST_QD, W_CV)
    vres = 0.0
    for k in range(6):
        v = abs(w[W_CV + k])
        if v > vres:
            vres = v
    for i in range(3):
        if w[P_LOCK + i] != 0.0:
            res = max(res, abs(w[S0 + ST_Q + 3 * i + Q_ZETA]))
            vres = max(vres, abs(w[S0 + ST_QD + 3 * i + Q_ZETA]))
    w[S0 + ST_RESG] = res
    w[S0 + ST_RESV] = vres


@njit(**JIT)
def step_kernel(w, effort, wrench):
    """One control period w[C_DT] (s) of the configured integrator under the held effort
    (6,) and wrench (3,).  Updates the state block of w; returns the status (0 ok).  On
    failure the state block is restored unchanged."""
    oq = S0 + ST_Q
    for k in range(ST_SIZE):
        w[W_BK + k] = w[S0 + k]
    st = set_forces(w, effort, wrench)
    method = int(w[C_METHOD])
    n = int(w[C_SUB])
    h = w[C_DT] / n
    iters = 0
    if method != 0:
        w[W_VALID] = 0.0
    if st == 0 and method == 2 and w[C_HSHIFT] != 0.0 and w[S0 + ST_NMEM] > 0.0:
        st = shift_history(w, h)
    if st == 0:
        for _ in range(n):
            if method == 0:
                st = rk4_substep(w, h)
            else:
                st, it = bdf_substep(w, h, method)
                iters += it
            if st != 0:
                break
    if st == 0:
        if method == 0:
            state_kkt(w)
        _finish(w)
        for k in range(ST_QD + 12 + 12 + 9 - ST_Q):  # q, qd, qdd, lam
            if not math.isfinite(w[oq + k]):
                st = 3
    if st != 0:
        for k in range(ST_SIZE):
            w[S0 + k] = w[W_BK + k]
        w[W_VALID] = 0.0
        return st
    w[S0 + ST_T] = w[W_BK + ST_T] + w[C_DT]
    for k in range(12):
        w[S0 + ST_FLAST + k] = w[W_TAU + k]
    w[S0 + ST_ITERS] = iters
    w[S0 + ST_STATUS] = 0.0
    return 0


@njit(**JIT)
def step_out_kernel(w, effort, wrench, pool, row):
    """:func:`step_kernel`, then (on success) the new state block copied into pool[row]."""
    st = step_kernel(w, effort, wrench)
    if st == 0:
        for k in range(ST_SIZE):
            pool[row, k] = w[S0 + k]
    return st


@njit(**JIT)
def load_kernel(w, t, q, qd, qdd, lam, memq, memqd, nmem, flast, use_flast, effort, wrench, compute_kkt):
    """Load a state into w.  With ``compute_kkt`` qdd and lam are recomputed from the KKT
    system under effort/wrench (an integrator's initial state, with the BDF2 past point),
    else taken as given (lam: 6 + n_locked).  f_last is ``flast`` if ``use_flast``, else the
    force of effort/wrench.  Returns the status."""
    st = set_forces(w, effort, wrench)
    if st != 0:
        return st
    w[S0 + ST_T] = t
    for k in range(12):
        w[S0 + ST_FLAST + k] = flast[k] if use_flast else w[W_TAU + k]
        w[S0 + ST_Q + k] = q[k]
        w[S0 + ST_QD + k] = qd[k]
        w[S0 + ST_MEMQ + k] = memq[k]
        w[S0 + ST_MEMQD + k] = memqd[k]
    w[S0 + ST_NMEM] = nmem
    if factor_mass_kkt(w, S0 + ST_Q, S0 + ST_QD, True) != 0:
        return 2
    w[W_VALID] = 1.0  # the terms and factors in w are those of the state
    if compute_kkt:
        state_kkt(w)
        if int(w[C_METHOD]) == 2:  # backward Taylor past point for the first BDF2 step
            h = w[C_DT] / w[C_SUB]
            for k in range(12):
                w[S0 + ST_MEMQ + k] = q[k] - h * qd[k] + 0.5 * h * h * w[S0 + ST_QDD + k]
                w[S0 + ST_MEMQD + k] = qd[k] - h * w[S0 + ST_QDD + k]
            w[S0 + ST_NMEM] = 1.0
    else:
        for k in range(12):
            w[S0 + ST_QDD + k] = qdd[k]
        for k in range(9):
            w[S0 + ST_LAM + k] = lam[k] if k < lam.size else 0.0
    _finish(w)
    w[S0 + ST_ITERS] = 0.0
    w[S0 + ST_STATUS] = 0.0
    return 0


def _entry_point(dispatcher: Any, *args: Any) -> Any:
    """The compiled (cached) entry point of ``dispatcher`` for the types of ``args``."""
    sig = tuple(numba.typeof(a) for a in args)
    ov = dispatcher.overloads.get(sig)
    if ov is None:
        dispatcher.compile(sig)  # loads the on-disk cache when it is there
        ov = dispatcher.overloads[sig]
    return ov.entry_point


def jit_kernels() -> tuple[Any, Any, Any]:
    """numba's entry points of :func:`step_kernel`, :func:`step_out_kernel` and
    :func:`load_kernel` for exactly the argument types :class:`CompiledStepper` passes (float64
    C-contiguous vectors, checked there; the pool; an int; floats and bools): calling them
    directly skips numba's per-call type dispatch, about a microsecond per period."""
    w, z12, z6, z3 = np.zeros(W_SIZE), np.zeros(12), np.zeros(6), np.zeros(3)
    return (_entry_point(step_kernel, w, z6, z3),
            _entry_point(step_out_kernel, w, z6, z3, np.zeros((1, ST_SIZE)), 0),
            _entry_point(load_kernel, w, 0.0, z12, z12, z12, np.zeros(9), z12, z12, 0.0, z12, False, z6, z3, True))
