"""Compile (first run after installation) or load from numba's on-disk cache every kernel of
:mod:`pkm_sim.fast`: ``python -m pkm_sim.fast_warmup`` (:func:`warmup`), about a minute once;
a cached start then takes about 0.8 s, most of it importing numba.
"""
from __future__ import annotations

import time

import numpy as np

from .fast import accelerations, cache_dir, model_terms, numba  # numba after fast has set its cache folder
from .fast_batch import run_batch
from .fast_layout import FAST_INTEGRATORS, ST_Q
from .fast_stepper import FastStepper

__all__ = ["warmup"]


def warmup(verbose: bool = False) -> float:
    """Compile (first run after installation) or load from the on-disk cache every kernel
    of :mod:`pkm_sim.fast`, by running each once on the bundled 3PRRR.  Returns the time taken (s).

    Run once after installation: ``python -m pkm_sim.fast_warmup``."""
    from .robot import load_robot

    t0 = time.perf_counter()
    robot = load_robot("3prrr")
    q = np.array([0.1, 2.0, 0.5, -0.05, -1.0, 0.8, 0.02, 1.5, -2.6, 0.03, 0.09, 0.56])
    model_terms(robot, q, np.zeros(12))
    for name in FAST_INTEGRATORS:
        s = FastStepper(robot, name, 1e-3, 1)
        s.load(0.0, q, np.zeros(12), np.zeros(12), np.zeros(6))
        s.reset(s.state_block()[ST_Q:ST_Q + 12], np.zeros(12))
    try:
        from .kinematics import inverse_kinematics  # noqa: F401  (a consistent state for one step)
        from . import dynamics as dy

        qq, qqd, _ = dy.complete_state(robot, (0.05, 0.0, 0.4), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        for name in FAST_INTEGRATORS:
            s = FastStepper(robot, name, 1e-3, 1)
            s.reset(qq, qqd)
            s.step(np.zeros(6), np.zeros(3))
            s.step_state(np.zeros(6), np.zeros(3))
        accelerations(robot, qq, qqd, np.zeros(6))
        accelerations(robot, qq, qqd, np.zeros(6), dense=True)
        run_batch(robot, qq, qqd, np.zeros((2, 6)), np.zeros((2, 6)), np.zeros((2, 6, 3)), threads=1)
    except ImportError:  # pragma: no cover
        pass
    dt = time.perf_counter() - t0
    if verbose:
        print(f"pkm_sim.fast: kernels ready in {dt:.2f} s (numba {numba.__version__}, cache {cache_dir()})")
    return dt


if __name__ == "__main__":  # python -m pkm_sim.fast_warmup
    warmup(verbose=True)
