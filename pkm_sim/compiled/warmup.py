"""Compile (first run after installation) or load from numba's on-disk cache every kernel of the
compiled backend (:mod:`pkm_sim.compiled`, the gradient flow of :mod:`pkm_sim.compiled.flow`, the study loop
of :mod:`pkm_sim.compiled.study_loop`, the optimised profile's :mod:`pkm_sim.compiled.profile`):
``python -m pkm_sim.compiled.warmup`` (:func:`warmup`), a minute or two once; a cached start is mostly
numba's import.
"""
from __future__ import annotations

import time

import numpy as np

from .cache import cache_dir
from .chains import pack_path
from .closed_loop import run_batch
from .flow import flow_extend, flow_sample_many, flow_start, pack_flow
from .inverse_dynamics import inverse_dynamics_kernel
from .jit import numba
from .layout import COMPILED_INTEGRATORS, ST_Q, pack_params
from .model import accelerations, model_terms
from .profile import profile_deflected, profile_kinematics
from .stepper import CompiledStepper
from .study_loop import M_SIZE, study_loop

__all__ = ["warmup"]


def warmup(verbose: bool = False) -> float:
    """Compile (first run after installation) or load from the on-disk cache every kernel
    of :mod:`pkm_sim.compiled`, by running each once on the bundled 3PRRR.  Returns the time taken (s).

    Run once after installation: ``python -m pkm_sim.compiled.warmup``."""
    from ..robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot("3prrr")
    q = np.array([0.1, 2.0, 0.5, -0.05, -1.0, 0.8, 0.02, 1.5, -2.6, 0.03, 0.09, 0.56])
    model_terms(robot, q, np.zeros(12))
    for name in COMPILED_INTEGRATORS:
        s = CompiledStepper(robot, name, 1e-3, 1)
        s.load(0.0, q, np.zeros(12), np.zeros(12), np.zeros(6))
        s.reset(s.state_block()[ST_Q:ST_Q + 12], np.zeros(12))
    try:
        from ..kinematics import inverse_kinematics  # noqa: F401  (a consistent state for one step)
        from .. import dynamics as dy

        qq, qqd, _ = dy.complete_state(robot, (0.05, 0.0, 0.4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        for name in COMPILED_INTEGRATORS:
            s = CompiledStepper(robot, name, 1e-3, 1)
            s.reset(qq, qqd)
            s.step(np.zeros(6), np.zeros(3))
            s.step_state(np.zeros(6), np.zeros(3))
        accelerations(robot, qq, qqd, np.zeros(6))
        accelerations(robot, qq, qqd, np.zeros(6), dense=True)
        run_batch(robot, qq, qqd, np.zeros((2, 6)), np.zeros((2, 6)), np.zeros((2, 6, 3)), threads=1)
        _study_kernels(robot, qq, qqd)
    except ImportError:  # pragma: no cover
        pass
    dt = time.perf_counter() - t0
    if verbose:
        print(f"pkm_sim.compiled: kernels ready in {dt:.2f} s (numba {numba.__version__}, cache {cache_dir()})")
    return dt


def _study_kernels(robot, q: np.ndarray, qd: np.ndarray) -> None:
    """The gradient flow and the study loop, once each with the argument types their callers pass
    (pkm_planner.redundancy.GradientFlow, pkm_tools.sweep.compiled)."""
    w = pack_params(robot)
    rows = pack_path([q[9:12], q[9:12] + 0.01], [0.0], [0.01])
    lim = np.array([[-0.1, 0.1]] * 3)
    f = pack_flow(gain=5.0, damping=30.0, stroke_stiffness=4e4, stroke_damping=400.0, max_acceleration=80.0, step=2e-4,
                  measure="log_det", margin_target=0.0, weight_type2=1.0, weight_leg_reach=1.0, leg_reach_threshold=0.3,
                  preview_time=0.15, soft=lim * 0.9, stop=lim * 0.95, limits=lim, active=(True, True, True),
                  branches=(1, 1, 1))
    z, v, a, counters = q[[0, 3, 6]].copy(), np.zeros(3), np.zeros(3), np.zeros(2, dtype=np.int64)
    flow_start(w, f, rows, 0.0, z, v, 2, a, counters)
    Z, V, A = np.zeros((8, 3)), np.zeros((8, 3)), np.zeros((8, 3))
    Z[0], V[0], A[0] = z, v, a
    flow_extend(w, f, rows, Z, V, A, 0, 4, 0.0, 0, counters)
    ts = np.arange(4) * 2e-4
    out = [np.zeros((4, 3)) for _ in range(3)]
    flow_sample_many(f, Z, V, A, 0, 0.0, ts, *out)
    inverse_dynamics_kernel(w, q, qd, np.zeros(12), np.zeros(6))
    X, Zs, b = q[None, 9:12].copy(), q[None, [0, 3, 6]].copy(), np.ones(3)  # the optimised profile's kernels
    m3, m2 = [np.zeros((1, 3)) for _ in range(2)], np.zeros((1, 2))
    profile_kinematics(w, X, Zs, b, True, np.zeros(1), m3[0], m3[1], np.zeros((1, 3)), np.zeros(1, dtype=np.bool_))
    profile_deflected(w, X, Zs, b, np.full(6, 1e-3), np.zeros(3), np.ones(3, dtype=np.bool_), 1e-6, True, m2,
                      np.zeros((1, 2, 3)))
    s = CompiledStepper(robot, "kkt_rk4", 2e-4, 1)
    s.reset(q, qd)
    n = 4
    zt = np.tile(q[[0, 3, 6]], (n, 1))
    gains = np.tile(np.array([[10.0, 1.0, 1.0, -np.inf, np.inf, -np.inf, np.inf, 0.0, 1.0, 0.0]]), (6, 1))
    study_loop(w, s.workspace(), rows, np.ones(3), zt, np.zeros((n, 3)), np.zeros((n, 3)), n, 200000, gains,
               np.zeros(6, dtype=np.int64), 0, True, np.full(6, 100.0), np.ones(6), np.zeros(3), np.ones(n), 5,
               np.zeros(M_SIZE), np.zeros(12))


if __name__ == "__main__":  # python -m pkm_sim.compiled.warmup
    warmup(verbose=True)
