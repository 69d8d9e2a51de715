"""The compiled stepper behind :class:`pkm_sim.Simulator`: :class:`CompiledStepper` and its states.

A :class:`CompiledStepper` holds one workspace (:mod:`pkm_sim.compiled.layout`) and calls three
compiled kernels of :mod:`pkm_sim.compiled` (a whole control step, the step writing its state
into a pool row, and the load of a state), loaded from numba's on-disk cache (compiled
once by ``python -m pkm_sim.compiled.warmup``; a cached start is mostly importing numba and
initialising LLVM).

Where numba cannot be imported, :func:`kernels` raises ImportError; the simulator then runs the
numpy reference and says so once per process (:func:`pkm_sim.compiled.fallback.warn_numpy_fallback`).
"""
from __future__ import annotations

import math
from typing import Any, NamedTuple, Sequence

import numpy as np

from ..errors import ConvergenceError
from .layout import (
    C_DENSE_TOL, C_DT, C_FTOL, C_HSHIFT, C_MAXIT, C_METHOD, C_PMAXIT, C_PTOL, C_SUB, C_XTOL, COMPILED_INTEGRATORS,
    METHOD_CODE, P_NLOCK, S0, ST_DETA, ST_EFF, ST_FLAST, ST_ITERS, ST_LAM, ST_MEMQ, ST_MEMQD, ST_NMEM, ST_Q,
    ST_QD, ST_QDD, ST_RESG, ST_RESV, ST_SIZE, ST_T, ST_TYPE1, ST_WR, STATUS_TEXT, as_robot, kernel_vector,
    pack_params,
)

__all__ = ["CompiledStepper", "make_stepper", "step_failure_message", "state_views", "state_class", "kernels", "Kernels",
           "ZERO_WRENCH"]


class Kernels(NamedTuple):
    """The compiled kernels a :class:`CompiledStepper` calls (numba entry points, see :mod:`pkm_sim.compiled`)."""

    step: Any  #: step_kernel(w, effort, wrench) -> status
    step_out: Any  #: step_out_kernel(w, effort, wrench, pool, row) -> status
    load: Any  #: load_kernel(w, t, q, qd, qdd, lam, memq, memqd, nmem, flast, use_flast, effort, wrench, kkt)


_KERNELS: Kernels | None = None


def kernels() -> Kernels:
    """numba's entry points of the stepper's kernels (loaded from its on-disk cache)."""
    global _KERNELS
    if _KERNELS is None:
        from .step import jit_kernels

        _KERNELS = Kernels(*jit_kernels())
    return _KERNELS


_F64 = np.dtype(np.float64)
_POOL_ROWS = 256
_new = object.__new__
_ND = np.ndarray
_S8 = (8,)


def _arg(x: Any) -> np.ndarray:
    """A contiguous, writable float64 vector for the kernels (numba types read-only and
    strided arrays differently: they would be compiled again)."""
    a = np.array(x, dtype=np.float64)  # a copy
    if a.ndim != 1:
        raise ValueError(f"effort and wrench must be vectors (6,) and (3,), got shape {a.shape}")
    return a
# never written (kept writable: numba compiles read-only arrays as another type)
_ZERO3 = np.zeros(3)
#: The zero wrench (3,), the default of :meth:`CompiledStepper.step` and :meth:`CompiledStepper.step_state` (never written).
ZERO_WRENCH = _ZERO3
_ZERO12 = np.zeros(12)


class CompiledStepper:
    """Compiled control steps of one robot: the engine behind :class:`pkm_sim.Simulator`.

    ``integrator`` one of :data:`COMPILED_INTEGRATORS`; ``dt`` the control period (s);
    ``substeps`` integrator steps per period; options as in :mod:`pkm_sim.integrators`:
    ``projection_tol`` (m) and ``max_projection_iterations`` (kkt_rk4), ``ftol``,
    ``xtol``, ``max_iterations`` and ``history_shift`` (bdf1/bdf2; the Newton step is
    safeguarded by a backtracking line search instead of the reference's dogleg, so
    ``initial_radius`` is accepted and ignored; same fixed point).  ``margin_measure``
    ("det" or "sigma") is that of the states' ``type2_margin``.  ``dense_tol``: a chain
    block G_i W_i with det <= dense_tol trace^2 switches the solve to the dense 6x6 Schur
    complement (a locked chain near its type-I singularity); a huge value forces the dense
    path everywhere (tests).

    The state lives in a flat array; :meth:`step` returns a fresh copy of it (the
    *state block*, ``ST_SIZE`` floats, see the ``ST_*`` offsets), which
    :func:`state_views` splits into named arrays.
    """

    def __init__(
        self, robot: Any, integrator: str = "kkt_rk4", dt: float = 1e-3, substeps: int = 1, *,
        projection_tol: float = 1e-14, max_projection_iterations: int = 10,
        ftol: float = 1e-13, xtol: float = 1e-14, max_iterations: int = 30, initial_radius: float | None = None,
        history_shift: bool = True, margin_measure: str = "det", dense_tol: float = 1e-9,
    ):
        if integrator not in METHOD_CODE:
            raise ValueError(f"integrator: expected one of {list(COMPILED_INTEGRATORS)}, got {integrator!r}")
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt: expected a control period > 0 s, got {dt!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ValueError(f"substeps: expected an integer >= 1, got {substeps!r}")
        for name, v in (("projection_tol", projection_tol), ("ftol", ftol), ("xtol", xtol)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name}: expected a tolerance > 0, got {v!r}")
        for name, v, lo in (("max_projection_iterations", max_projection_iterations, 0),
                            ("max_iterations", max_iterations, 1)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                raise ValueError(f"{name}: expected an integer >= {lo}, got {v!r}")
        self.robot = as_robot(robot)
        self.integrator = integrator
        self.dt = float(dt)
        self.substeps = int(substeps)
        w = pack_params(self.robot)
        w[C_DT], w[C_SUB], w[C_METHOD] = self.dt, self.substeps, METHOD_CODE[integrator]
        w[C_PTOL], w[C_PMAXIT] = projection_tol, max_projection_iterations
        w[C_FTOL], w[C_XTOL], w[C_MAXIT] = ftol, xtol, max_iterations
        w[C_HSHIFT] = 1.0 if history_shift else 0.0
        if not (isinstance(dense_tol, (int, float)) and dense_tol >= 0.0):
            raise ValueError(f"dense_tol: expected a number >= 0, got {dense_tol!r}")
        w[C_DENSE_TOL] = dense_tol
        self._w = w
        self.n_locked = int(w[P_NLOCK])
        if margin_measure not in ("det", "sigma"):
            raise ValueError(f"margin_measure: expected 'det' or 'sigma', got {margin_measure!r}")
        self.margin_measure = margin_measure
        # per-stepper subclass: the constants are class attributes, a state holds only its block
        self._cls = type("BlockSimState", (state_class(),), {"_nl": self.n_locked, "_mm": margin_measure,
                                                             "_robot": self.robot, "__module__": __name__})
        self._new_pool()
        k = kernels()
        self._ep_step, self._ep_out, self._ep_load = k.step, k.step_out, k.load

    # -- state
    def reset(self, q: Sequence[float], qd: Sequence[float], t: float = 0.0,
              effort: Sequence[float] = (0.0,) * 6, wrench: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Start at (q, qd) at time t (s), qdd and lam from the KKT system under effort/wrench
        (what the integrators' ``initial_state`` does).  Returns the state block."""
        st = self._ep_load(self._w, float(t), kernel_vector("q", q, 12), kernel_vector("qd", qd, 12), _ZERO12, np.zeros(9),
                           _ZERO12, _ZERO12, 0.0, _ZERO12, False,
                           kernel_vector("effort", effort, 6), kernel_vector("wrench", wrench, 3), True)
        self._check(st, "reset")
        return self.state_block()

    def load(self, t: float, q: Sequence[float], qd: Sequence[float], qdd: Sequence[float], lam: Sequence[float],
             memory: Sequence[tuple[Sequence[float], Sequence[float]]] = (), f_last: Sequence[float] | None = None,
             effort: Sequence[float] = (0.0,) * 6, wrench: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """Restore a full state (e.g. a :class:`pkm_sim.SimState`): ``lam`` (6 + n_locked,),
        ``memory`` the BDF history ((q, qd) of the previous step, newest first), ``f_last``
        (12,) the generalised force of the last step (default: that of effort/wrench)."""
        lam = np.array(lam, dtype=float)  # a writable copy
        if lam.shape != (6 + self.n_locked,):
            raise ValueError(f"lam: expected shape ({6 + self.n_locked},), got {lam.shape}")
        mq, mqd, nmem = _ZERO12, _ZERO12, 0.0
        if len(memory):
            mq, mqd, nmem = kernel_vector("memory q", memory[0][0], 12), kernel_vector("memory qd", memory[0][1], 12), 1.0
        fl = _ZERO12 if f_last is None else kernel_vector("f_last", f_last, 12)
        st = self._ep_load(self._w, float(t), kernel_vector("q", q, 12), kernel_vector("qd", qd, 12),
                           kernel_vector("qdd", qdd, 12), lam, mq, mqd, nmem, fl, f_last is not None,
                           kernel_vector("effort", effort, 6), kernel_vector("wrench", wrench, 3), False)
        self._check(st, "load")
        return self.state_block()

    def state_block(self) -> np.ndarray:
        """A copy of the current state block (ST_SIZE,)."""
        return self._w[S0:S0 + ST_SIZE].copy()

    def workspace(self) -> np.ndarray:
        """A copy of the whole workspace (W_SIZE,), from which :func:`~pkm_sim.compiled.closed_loop.run_batch` starts."""
        return self._w.copy()

    # -- stepping
    def step(self, effort: np.ndarray, wrench: np.ndarray = _ZERO3) -> np.ndarray:
        """One control period under held ``effort`` (6,) and ``wrench`` (3,); returns a copy
        of the new state block.  Raises ValueError (bad input) or ConvergenceError (the
        state is then unchanged)."""
        if type(effort) is not np.ndarray or effort.dtype is not _F64 or effort.strides != _S8:
            effort = _arg(effort)
        if type(wrench) is not np.ndarray or wrench.dtype is not _F64 or wrench.strides != _S8:
            wrench = _arg(wrench)
        st = self._ep_step(self._w, effort, wrench)
        if st:
            self._check(st, "step", effort, wrench)
        return self._w[S0:S0 + ST_SIZE].copy()

    # -- the Simulator hook: SimState in, SimState out
    def _state(self, block: np.ndarray) -> Any:
        block.setflags(write=False)
        s = _new(self._cls)
        _SET_BLOCK(s, block)
        return s

    def _new_pool(self) -> None:
        # states are rows of a pool: the kernel writes the next row, a read-only view of it is
        # the state (no copy, no flag change per step); a pool lives while one of its states does
        self._pool = np.empty((_POOL_ROWS, ST_SIZE))
        pool_ro = self._pool.view()
        pool_ro.setflags(write=False)
        self._rows = list(pool_ro)  # the row views, made in one go
        self._row = 0

    def reset_state(self, q: Sequence[float], qd: Sequence[float], t: float = 0.0) -> Any:
        """:meth:`reset` returning a :class:`pkm_sim.SimState` (zero effort and wrench)."""
        return self._state(self.reset(q, qd, t))

    def step_state(self, effort: np.ndarray, wrench: np.ndarray = _ZERO3) -> Any:
        """:meth:`step` returning a :class:`pkm_sim.SimState` (the hot path of Simulator.step)."""
        if type(effort) is not _ND or effort.dtype is not _F64 or effort.strides != _S8:
            effort = _arg(effort)
        if type(wrench) is not _ND or wrench.dtype is not _F64 or wrench.strides != _S8:
            wrench = _arg(wrench)
        row = self._row
        st = self._ep_out(self._w, effort, wrench, self._pool, row)
        if st:
            self._check(st, "step", effort, wrench)
        s = _new(self._cls)
        _SET_BLOCK(s, self._rows[row])
        if row + 1 == _POOL_ROWS:
            self._new_pool()
        else:
            self._row = row + 1
        return s

    def load_state(self, state: Any) -> Any:
        """Load a :class:`pkm_sim.SimState` (any backend's) so that the next step continues from it."""
        b = getattr(state, "_b", None)
        if b is not None and b.shape == (ST_SIZE,) and self._w[S0 + ST_T] == b[ST_T] and np.array_equal(
                self._w[S0:S0 + ST_SIZE], b):
            return state  # already the current state
        f_last = getattr(state, "f_last", None)
        self.load(state.t, state.q, state.qd, state.qdd, state.lam, state.memory, f_last, state.effort, state.wrench)
        return state

    def _check(self, st: int, what: str, effort: Any = None, wrench: Any = None) -> None:
        if st == 0:
            return
        if st in (4, 6):
            raise ValueError(f"{what}: {STATUS_TEXT[st]}; effort = {np.asarray(effort).tolist()}, "
                             f"wrench = {np.asarray(wrench).tolist()}")
        raise ConvergenceError(step_failure_message(self, what, float(self._w[S0 + ST_T]), STATUS_TEXT.get(st, str(st))))

    def __repr__(self) -> str:
        return (f"CompiledStepper(robot={self.robot.name!r}, integrator={self.integrator!r}, dt={self.dt:g}, "
                f"substeps={self.substeps})")


def step_failure_message(stepper: CompiledStepper, what: str, t: float, reason: str) -> str:
    """The words of a failed step of ``stepper`` (its integrator and step) from t (s) for ``reason``,
    as :class:`~pkm_sim.errors.ConvergenceError` carries them (the state is left at t)."""
    return (f"{stepper.integrator} (compiled, h = {stepper.dt / stepper.substeps:g} s): {what} from t = {t:.9g} s failed: "
            f"{reason}; the state is left at t = {t:.9g} s")


_STATE_CLASS: Any = None
_SET_BLOCK: Any = None  # the slot setter of BlockSimState._b


def _plain_state(fields: dict) -> Any:
    from ..sim_state import SimState

    return SimState(**fields)


def state_class() -> type:
    """:class:`pkm_sim.SimState` subclass whose fields are read-only views of one state block
    (what :meth:`CompiledStepper.step_state` returns): same attributes, nothing computed until
    read.  ``type2_margin`` with ``margin_measure="sigma"`` is computed from q on access."""
    global _STATE_CLASS
    if _STATE_CLASS is not None:
        return _STATE_CLASS
    from ..sim_state import SimState

    def _field(off: int, n: int):
        return property(lambda self: self._b[off:off + n])

    class BlockSimState(SimState):
        """A :class:`pkm_sim.SimState` backed by a read-only state block of the workspace (pkm_sim.compiled.layout)."""

        __slots__ = ("_b",)  # the block; set through the slot (the dataclass is frozen)

        _nl = 0  # number of locked chains (per-stepper subclasses set these three)
        _mm = "det"  # margin measure
        _robot = None

        q = _field(ST_Q, 12)
        qd = _field(ST_QD, 12)
        qdd = _field(ST_QDD, 12)
        effort = _field(ST_EFF, 6)
        wrench = _field(ST_WR, 3)
        f_last = _field(ST_FLAST, 12)

        @property
        def t(self) -> float:
            return float(self._b[ST_T])

        @property
        def lam(self) -> np.ndarray:
            return self._b[ST_LAM:ST_LAM + 6 + self._nl]

        @property
        def det_A_normalized(self) -> float:
            return float(self._b[ST_DETA])

        @property
        def type2_margin(self) -> float:
            if self._mm == "det":
                return abs(float(self._b[ST_DETA]))
            from .. import kinematics as kin

            q = self.q
            A, _ = kin.jacobian_matrices(self._robot, q[9:12], q[[1, 4, 7]], q[[2, 5, 8]], q[[0, 3, 6]],
                                         check_stroke=False)
            return float(kin.type2_margin(A, self._robot, self._mm))

        @property
        def constraint_residual(self) -> float:
            return float(self._b[ST_RESG])

        @property
        def velocity_residual(self) -> float:
            return float(self._b[ST_RESV])

        @property
        def newton_iterations(self) -> int:
            return int(self._b[ST_ITERS])

        @property
        def memory(self) -> tuple:
            b = self._b
            return ((b[ST_MEMQ:ST_MEMQ + 12], b[ST_MEMQD:ST_MEMQD + 12]),) if b[ST_NMEM] > 0 else ()

        @property
        def block(self) -> np.ndarray:
            """The read-only state block (pkm_sim.compiled layout)."""
            return self._b

        def __reduce__(self):
            # pickled / copied as a plain SimState with the same values (the class is per stepper)
            import dataclasses

            return _plain_state, ({f.name: getattr(self, f.name) for f in dataclasses.fields(SimState)},)

    global _SET_BLOCK
    _SET_BLOCK = BlockSimState._b.__set__
    _STATE_CLASS = BlockSimState
    return BlockSimState


def state_views(block: np.ndarray, n_locked: int) -> dict[str, Any]:
    """Named views of a state block: t, q, qd, qdd, lam (6 + n_locked), effort, wrench,
    det_A_normalized, constraint_residual, velocity_residual, newton_iterations, memory,
    type1_indicator."""
    memory = ((block[ST_MEMQ:ST_MEMQ + 12], block[ST_MEMQD:ST_MEMQD + 12]),) if block[ST_NMEM] > 0 else ()
    return dict(
        t=float(block[ST_T]), q=block[ST_Q:ST_Q + 12], qd=block[ST_QD:ST_QD + 12], qdd=block[ST_QDD:ST_QDD + 12],
        lam=block[ST_LAM:ST_LAM + 6 + n_locked], effort=block[ST_EFF:ST_EFF + 6], wrench=block[ST_WR:ST_WR + 3],
        det_A_normalized=float(block[ST_DETA]), constraint_residual=float(block[ST_RESG]),
        velocity_residual=float(block[ST_RESV]), newton_iterations=int(block[ST_ITERS]), memory=memory,
        type1_indicator=float(block[ST_TYPE1]), f_last=block[ST_FLAST:ST_FLAST + 12],
    )


def make_stepper(robot: Any, integrator: str = "kkt_rk4", dt: float = 1e-3, substeps: int = 1, **options) -> CompiledStepper:
    """The :class:`CompiledStepper` for ``robot`` (the hook :class:`pkm_sim.Simulator` calls)."""
    return CompiledStepper(robot, integrator, dt, substeps, **options)
