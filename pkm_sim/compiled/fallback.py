"""Where numba cannot be imported: what runs instead of the compiled kernels, said once per process.

Reading this module needs no numba (nor does :func:`compiled_inverse_dynamics`, which returns None
there)."""
from __future__ import annotations

import warnings
from typing import Any

__all__ = ["NumpyFallbackWarning", "NUMPY_FALLBACKS", "warn_numpy_fallback", "compiled_inverse_dynamics"]


class NumpyFallbackWarning(RuntimeWarning):
    """The compiled kernels cannot be had (numba cannot be imported): a numpy reference runs."""


#: What runs on numpy instead of the compiled kernels, and about how much slower it is per call.
NUMPY_FALLBACKS: dict[str, str] = {
    "simulator": "the simulator steps with the numpy reference model (pkm_sim.integrators), "
                 "about 150 times slower per control period",
    "feedforward": "the controller's inverse-dynamics feed-forward uses the numpy reference "
                   "(pkm_sim.dynamics.inverse_dynamics), about 3 times slower",
    "gradient_flow": "the planner's gradient flow (eq. 22) integrates in Python (pkm_planner.redundancy), "
                     "about 50 times slower per step",
    "study_loop": "the study's runs use the Python loop (pkm_tools.experiment.runs.run_core), "
                  "about 20 times slower",
}
_WARNED: set[str] = set()


def warn_numpy_fallback(what: str, exc: BaseException) -> None:
    """Warn (:class:`NumpyFallbackWarning`, once per process for each ``what`` of
    :data:`NUMPY_FALLBACKS`) that the numpy reference replaces the compiled kernels, why
    (``exc``, the ImportError) and how to get them back."""
    if what in _WARNED:
        return
    _WARNED.add(what)
    warnings.warn(
        f"numba cannot be imported ({exc}): "
        f"{NUMPY_FALLBACKS[what]}; install numba (pip install numba, apt install python3-numba) "
        "and run python3 -m pkm_sim.compiled.warmup once",
        NumpyFallbackWarning, stacklevel=3)


def compiled_inverse_dynamics(robot: Any) -> Any:
    """The compiled eq. 20 of ``robot`` (:class:`~pkm_sim.compiled.inverse_dynamics.InverseDynamics`, its
    kernel loaded now), or None where numba cannot be imported (said once: the numpy reference runs)."""
    try:
        from .inverse_dynamics import InverseDynamics
    except ImportError as exc:
        warn_numpy_fallback("feedforward", exc)
        return None
    return InverseDynamics(robot)
