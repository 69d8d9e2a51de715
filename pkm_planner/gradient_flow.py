"""The gradient flow of paper eq. 22, zeta'' = k_phi grad phi + Gamma: the ``gradient`` strategy
(:class:`GradientFlow`) over the objective of :mod:`pkm_planner.phi`."""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from pkm_sim.errors import ConfigError

from .phi import PhiParams, ScalarPhi, phi_terms
from .redundancy import RedundancyStrategy, check_zeta, register_strategy
from .trajectory import PosePath

__all__ = ["GradientFlow", "GRADIENT_MODES", "hermite_quintic"]

GRADIENT_MODES = ("analytic", "central_difference")


def hermite_quintic(t: float, t0: float, h: float, p0, v0, a0, p1, v1, a1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The quintic on [t0, t0 + h] matching position, velocity and acceleration at both ends;
    returns its value and first two time derivatives at t (C2 interpolation of the flow's grid)."""
    s = (t - t0) / h
    V0, V1 = v0 * h, v1 * h
    A0, A1 = a0 * h * h, a1 * h * h
    dp = p1 - p0
    c3 = 10.0 * dp - 6.0 * V0 - 4.0 * V1 - 1.5 * A0 + 0.5 * A1
    c4 = -15.0 * dp + 8.0 * V0 + 7.0 * V1 + 1.5 * A0 - A1
    c5 = 6.0 * dp - 3.0 * (V0 + V1) - 0.5 * (A0 - A1)
    c2 = 0.5 * A0
    p = p0 + s * (V0 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    dps = V0 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    ddps = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return p, dps / h, ddps / (h * h)


def _num(name: str, v: Any, lo: float, hi: float, unit: str, lo_open: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
        raise ConfigError(f"parameter {name!r} has value {v!r}; valid: a finite number in [{lo}, {hi}] {unit}")
    v = float(v)
    if v > hi or v < lo or (lo_open and v == lo):
        br = "(" if lo_open else "["
        raise ConfigError(f"parameter {name!r} has value {v!r}; valid: {br}{lo}, {hi}] {unit}")
    return v


@register_strategy("gradient")
class GradientFlow(RedundancyStrategy):
    """Paper eq. 22: zeta'' = k_phi grad phi(zeta, t) + Gamma(zeta, zeta'), active sliders only.

    phi(zeta, t) (see :func:`phi_terms`, unit-free) is the mean of the fixed-pose phi at the
    planned pose X(t) and, with ``preview_time`` tau > 0 (s), at X(t + tau): the paper lets phi
    depend on t, and looking ahead lets the sliders start moving before the margin drops.
    grad phi is in 1/m, so the gain ``gain`` k_phi is in m^2/s^2.  Gamma (m/s^2) is

    * ``-damping * zeta'`` (damping c, 1/s): convergence to a maximiser;
    * end-of-stroke springs and dampers: within ``stroke_margin`` (m) of either end,
      ``-stroke_stiffness * penetration - stroke_damping * zeta'`` (1/s^2, 1/s);

    ``max_acceleration`` (m/s^2, 0 = none) bounds |zeta''| per slider (so the carriage forces
    stay bounded), with a braking governor that, once the deceleration needed to stop half-way
    into the end zone exceeds half that bound, applies it, so a bounded acceleration cannot carry
    a carriage into the hard stop.  A hard stop (zeta clipped, zeta' = 0) is the last resort;
    :attr:`stroke_hits` counts it, :attr:`governor_steps` the braking steps.

    Defaults (tuned on the paper path, branches +1): ``log_det`` (a barrier: the flow cannot
    cross det A = 0, which the plain ``det`` measure does on the PRRR+2RRR), gain 5 m^2/s^2,
    damping 30 1/s, preview 0.15 s, |zeta''| <= 80 m/s^2.  min |det A|/(l3^3 h) along the path:
    3PRRR 1.23, 2PRRR+RRR 1.24 (fixed zeta = (0.1, -0.05, 0.02) m: 1.06), PRRR+2RRR 0.31 (the
    best attainable on the det < 0 side at the end pose is about 0.36); zeta = 0 crosses 0 at
    t = 0.261 s.  Without the preview and the bound the maximiser jumps across the stroke during
    the fast move (docs/model.md, reference path) and the carriages are driven at several hundred m/s^2.

    Integration: fixed step ``step`` (s) on the grid t0 + k step, velocity Verlet with the
    (linear) damping treated by the trapezoidal rule, one phi-gradient per pose per step; between
    grid points (zeta, zeta', zeta'') come from the quintic Hermite interpolant of the grid values,
    so positions, velocities and accelerations are consistent and the result depends only on the
    parameters, not on when it is sampled.  ``gradient``: ``analytic`` (default) or
    ``central_difference`` (step ``fd_step`` m; required for measure ``sigma``).

    ``initial_zeta`` (m) is the start position (locked chains 0); with ``settle_time`` > 0 (s) the
    flow first runs that long at the frozen start pose X(t0), and starts at rest where it settled.

    The integration runs in the compiled backend (:mod:`pkm_sim.compiled.flow`, the same step the study
    loop uses) unless ``integration="python"`` (the readable :meth:`_drive` and :meth:`_advance`
    below, the reference the compiled step is tested against), ``gradient="central_difference"``
    (Python only) or numba cannot be imported (then Python, with one warning per process).
    """

    DEFAULTS: dict[str, Any] = dict(
        measure="log_det", margin_target=0.0, weight_type2=1.0, weight_leg_reach=1.0, leg_reach_threshold=0.3,
        gain=5.0, damping=30.0, stroke_margin=0.015, stroke_stiffness=4.0e4, stroke_damping=400.0,
        max_acceleration=80.0, step=2e-4, gradient="analytic", fd_step=1e-6,
        initial_zeta=(0.0, 0.0, 0.0), settle_time=0.0, preview_time=0.15,
    )

    def __init__(self, robot, path, branches=None, *, integration: str = "compiled", **params: Any) -> None:
        super().__init__(robot, path, branches)
        if integration not in ("compiled", "python"):
            raise ConfigError(f"parameter 'integration' has value {integration!r}; valid: 'compiled' or 'python'")
        unknown = set(params) - set(self.DEFAULTS)
        if unknown:
            raise ConfigError(f"strategy 'gradient': unknown parameter(s) {sorted(unknown)}; valid: {sorted(self.DEFAULTS)}")
        p = {**self.DEFAULTS, **params}
        self.phi_params = PhiParams(p["measure"], p["margin_target"], p["weight_type2"], p["weight_leg_reach"],
                                    p["leg_reach_threshold"])
        self.phi_params.validate()
        self.gain = _num("gain", p["gain"], 0.0, 1e6, "m^2/s^2")
        self.damping = _num("damping", p["damping"], 0.0, 1e5, "1/s")
        half = 0.5 * self.robot.stroke
        self.stroke_margin = _num("stroke_margin", p["stroke_margin"], 0.0, max(half, 0.0), "m")
        self.stroke_stiffness = _num("stroke_stiffness", p["stroke_stiffness"], 0.0, 1e9, "1/s^2")
        self.stroke_damping = _num("stroke_damping", p["stroke_damping"], 0.0, 1e6, "1/s")
        self.max_acceleration = _num("max_acceleration", p["max_acceleration"], 0.0, 1e6, "m/s^2 (0 = no bound)")
        self.step = _num("step", p["step"], 0.0, 0.01, "s", lo_open=True)
        if p["gradient"] not in GRADIENT_MODES:
            raise ConfigError(f"parameter 'gradient' has value {p['gradient']!r}; valid: one of {list(GRADIENT_MODES)}")
        if self.phi_params.measure == "sigma" and p["gradient"] != "central_difference":
            raise ConfigError("parameter 'gradient' must be 'central_difference' with measure 'sigma' (no analytic gradient)")
        self.gradient_mode = p["gradient"]
        self.fd_step = _num("fd_step", p["fd_step"], 0.0, 1e-2, "m", lo_open=True)
        self.initial = check_zeta(self.robot, "initial_zeta", p["initial_zeta"])
        self.settle_time = _num("settle_time", p["settle_time"], 0.0, 100.0, "s")
        self.preview_time = _num("preview_time", p["preview_time"], 0.0, 10.0, "s")
        self._p = p
        self._scalar = ScalarPhi(self.robot, self.branches, self.phi_params, self.active)
        lim = self.limits
        self._soft_lo = lim[:, 0] + self.stroke_margin
        self._soft_hi = lim[:, 1] - self.stroke_margin
        self._stop_lo = lim[:, 0] + 0.5 * self.stroke_margin
        self._stop_hi = lim[:, 1] - 0.5 * self.stroke_margin
        self._counters = np.zeros(2, dtype=np.int64)  # steps that hit the stroke's end, braking steps
        self._fast = self._compiled_kernels() if integration == "compiled" and self.gradient_mode == "analytic" else None
        self.reset(path.start_time)
        if self._fast is not None:  # the kernels loaded now (numba: from its cache, some ms), not in a period
            self._fast[0].flow_extend(self._fast[1], self._fast[2], self._path_rows, self._Z, self._V, self._A, 0, 0,
                                      self._t0, 0, np.zeros(2, dtype=np.int64))
            e = np.zeros((0, 3))
            self._fast[0].flow_sample_many(self._fast[2], self._Z, self._V, self._A, 0, self._t0, np.zeros(0), e, e, e)

    @property
    def integration(self) -> str:
        """"compiled" (:mod:`pkm_sim.compiled.flow`) or "python" (the readable :meth:`_advance`)."""
        return "python" if self._fast is None else "compiled"

    @property
    def stroke_hits(self) -> int:
        """Integration steps since the last reset in which a slider reached the end of its stroke."""
        return int(self._counters[0])

    @property
    def governor_steps(self) -> int:
        """Integration steps since the last reset in which the braking governor acted."""
        return int(self._counters[1])

    def _compiled_kernels(self) -> Any:
        """The compiled flow (:mod:`pkm_sim.compiled.flow`) and its packed parameters; None (the Python
        integration, said once) where numba cannot be imported."""
        try:
            from pkm_sim.compiled import flow as fast_flow, layout as fast_layout
        except ImportError as exc:
            from pkm_sim.compiled.fallback import warn_numpy_fallback

            warn_numpy_fallback("gradient_flow", exc)
            return None
        pp = self.phi_params
        lim = self.limits
        f = fast_flow.pack_flow(
            gain=self.gain, damping=self.damping, stroke_stiffness=self.stroke_stiffness,
            stroke_damping=self.stroke_damping, max_acceleration=self.max_acceleration, step=self.step,
            measure=pp.measure, margin_target=pp.margin_target, weight_type2=pp.weight_type2,
            weight_leg_reach=pp.weight_leg_reach, leg_reach_threshold=pp.leg_reach_threshold, preview_time=self.preview_time,
            soft=np.column_stack([self._soft_lo, self._soft_hi]), stop=np.column_stack([self._stop_lo, self._stop_hi]),
            limits=lim, active=self.active, branches=self.branches)
        return fast_flow, fast_layout.pack_params(self.robot), f

    def _packed_path(self) -> np.ndarray:
        """The path as the compiled kernels take it (:func:`pkm_sim.compiled.chains.pack_path`)."""
        return self.path.compiled_rows()

    def params(self) -> dict[str, Any]:
        out = dict(self._p)
        out["initial_zeta"] = [float(v) for v in self.initial]
        return out

    # --- the right-hand side of eq. 22 ------------------------------------------------
    def gradient_phi(self, zeta: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """grad phi (1/m), (3,), at a fixed pose (m, m, rad); zeros for locked chains."""
        pp = self.phi_params
        if self.gradient_mode == "analytic":
            return np.array(self._scalar.grad(pose, zeta))
        idx = np.flatnonzero(self.active)
        Z = np.repeat(zeta[None, :], 2 * idx.size, axis=0)
        for j, i in enumerate(idx):
            Z[2 * j, i] += self.fd_step
            Z[2 * j + 1, i] -= self.fd_step
        phi, _, _, _, _ = phi_terms(self.robot, pose, Z, self.branches, pp, self.active, gradient=False)
        g = np.zeros(3)
        g[idx] = (phi[0::2] - phi[1::2]) / (2.0 * self.fd_step)
        return g

    def poses_at(self, t: float) -> list[np.ndarray]:
        """The poses phi(., t) looks at: X(t), and X(t + preview_time) when preview_time > 0."""
        if self.preview_time > 0.0:
            return [self.path.evaluate(t)[0], self.path.evaluate(t + self.preview_time)[0]]
        return [self.path.evaluate(t)[0]]

    def gradient_at(self, zeta: np.ndarray, poses: list[np.ndarray]) -> np.ndarray:
        """grad phi(zeta, t) (1/m): the mean of the fixed-pose gradients over :meth:`poses_at`."""
        g = self.gradient_phi(zeta, poses[0])
        for pose in poses[1:]:
            g = g + self.gradient_phi(zeta, pose)
        return g / len(poses)

    def _drive(self, zeta: np.ndarray, poses: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Velocity-independent acceleration g(zeta, t) (m/s^2) and damping coefficient C(zeta) (1/s),
        so that zeta'' = g - C zeta' (before the acceleration bound)."""
        g = self.gain * self.gradient_at(zeta, poses)
        pen = np.maximum(zeta - self._soft_hi, 0.0) - np.maximum(self._soft_lo - zeta, 0.0)
        g = g - self.stroke_stiffness * pen
        C = self.damping + np.where(pen != 0.0, self.stroke_damping, 0.0)
        g[~self.active] = 0.0
        return g, C

    def _advance(self, z: np.ndarray, v: np.ndarray, a: np.ndarray, poses_next: list[np.ndarray]):
        h = self.step
        zn = z + h * v + 0.5 * h * h * a
        lim = self.limits
        hit = (zn < lim[:, 0]) | (zn > lim[:, 1])
        if np.any(hit & self.active):
            self._counters[0] += 1
        zn = np.clip(zn, lim[:, 0], lim[:, 1])
        g, C = self._drive(zn, poses_next)
        vn = (v + 0.5 * h * (a + g)) / (1.0 + 0.5 * h * C)
        an = g - C * vn
        amax = self.max_acceleration
        if amax > 0.0:
            if np.any(np.abs(an) > amax):
                an = np.clip(an, -amax, amax)
                vn = v + 0.5 * h * (a + an)
            # braking governor: the deceleration that stops the carriage at the stop point
            # (half-way into the end zone) ahead; engaged once it exceeds amax / 2, so a bounded
            # acceleration cannot carry the carriage into the hard stop
            d = np.where(vn > 0.0, self._stop_hi - zn, zn - self._stop_lo)
            need = np.minimum(vn * vn / (2.0 * np.maximum(d, 1e-9)), np.abs(vn) / h)
            brake = self.active & (need > 0.5 * amax) & (np.sign(vn) * an > -need)
            if np.any(brake):
                an = np.where(brake, -np.sign(vn) * need, an)
                vn = v + 0.5 * h * (a + an)
                self._counters[1] += 1
        vn[hit] = 0.0
        zn[~self.active] = 0.0
        vn[~self.active] = 0.0
        an[~self.active] = 0.0
        return zn, vn, an

    # --- interface ---------------------------------------------------------------------
    def reset(self, t0: float = 0.0, zeta0: Sequence[float] | None = None,
              zeta_d0: Sequence[float] | None = None) -> None:
        """Start at t0 (s) from zeta0 (m; default ``initial_zeta``) and zeta_d0 (m/s; default 0)."""
        self._t0 = _num("t0", t0, -1e9, 1e9, "s")
        z = self.initial.copy() if zeta0 is None else check_zeta(self.robot, "zeta0", zeta0)
        v = np.zeros(3) if zeta_d0 is None else np.array(zeta_d0, dtype=float).reshape(3)
        if not np.all(np.isfinite(v)):
            raise ConfigError(f"parameter 'zeta_d0' has value {v.tolist()}; valid: finite slider rates (m/s)")
        v[~self.active] = 0.0
        self._counters[:] = 0
        settle = int(round(self.settle_time / self.step)) if self.settle_time > 0.0 and zeta0 is None else 0
        key = (self._t0, self.path, self.integration, z.tobytes(), v.tobytes(), settle)
        start = getattr(self, "_start", None)
        if start is not None and start[0] == key:  # the same start again (a planner resets what it built): kept
            z, v, a, counters = (x.copy() for x in start[1:])
            self._counters[:] = counters
        elif self._fast is not None:
            fast_flow, w, f = self._fast
            self._path_rows = self._packed_path()
            a = np.zeros(3)
            fast_flow.flow_start(w, f, self._path_rows, self._t0, z, v, settle, a, self._counters)
        else:
            a = self._start_python(z, v, settle)
        self._start = (key, z.copy(), v.copy(), a.copy(), self._counters.copy())
        cap = 4096
        self._Z = np.empty((cap, 3))
        self._V = np.empty((cap, 3))
        self._A = np.empty((cap, 3))
        self._Z[0], self._V[0], self._A[0] = z, v, a
        self._k0 = 0  # grid index of row 0 of the buffers
        self._n = 1  # rows filled

    def _start_python(self, z: np.ndarray, v: np.ndarray, settle: int) -> np.ndarray:
        """The readable start of :meth:`reset`: ``settle`` steps at the frozen start pose from (z, v),
        then at rest; z and v are updated in place; returns the acceleration at t0."""
        pose0 = [self.path.evaluate(self._t0)[0]] * (2 if self.preview_time > 0.0 else 1)
        if settle > 0:
            g, C = self._drive(z, pose0)
            a = g - C * v
            zz, vv = z, v
            for _ in range(settle):
                zz, vv, a = self._advance(zz, vv, a, pose0)
            z[:] = zz
            v[:] = 0.0
        g, C = self._drive(z, self.poses_at(self._t0))
        a = g - C * v
        if self.max_acceleration > 0.0:
            a = np.clip(a, -self.max_acceleration, self.max_acceleration)
        a[~self.active] = 0.0
        return a

    def _extend_to(self, k: int) -> None:
        """Integrate until grid node k is available."""
        while self._k0 + self._n - 1 < k:
            if self._n == self._Z.shape[0]:
                if self._n >= 200_000:  # keep the last half (20 s at 0.1 ms): memory stays bounded
                    keep = self._n // 2
                    for arr in (self._Z, self._V, self._A):
                        arr[:keep] = arr[self._n - keep:self._n]
                    self._k0 += self._n - keep
                    self._n = keep
                else:
                    for name in ("_Z", "_V", "_A"):
                        old = getattr(self, name)
                        new = np.empty((2 * old.shape[0], 3))
                        new[: self._n] = old[: self._n]
                        setattr(self, name, new)
            j = self._n - 1
            if self._fast is not None:  # as many nodes as fit in the buffers, in one compiled call
                fast_flow, w, f = self._fast
                j1 = min(k - self._k0, self._Z.shape[0] - 1)
                fast_flow.flow_extend(w, f, self._path_rows, self._Z, self._V, self._A, j, j1, self._t0, self._k0,
                                      self._counters)
                self._n = j1 + 1
                continue
            kn = self._k0 + j + 1
            poses = self.poses_at(self._t0 + kn * self.step)
            self._Z[j + 1], self._V[j + 1], self._A[j + 1] = self._advance(self._Z[j], self._V[j], self._A[j], poses)
            self._n += 1

    def continue_on(self, path: PosePath, t: float) -> None:
        """The flow goes on from its state at ``t`` (s): the grid nodes up to the first one at or
        after ``t`` are kept (every sample up to ``t`` is unchanged), the later ones are integrated
        again with phi on ``path``."""
        k = max(0, math.ceil((t - self._t0) / self.step - 1e-9))
        self._extend_to(k)
        self._n = max(1, k - self._k0 + 1)
        self.path = path

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not math.isfinite(t):
            raise ValueError(f"parameter 't' has value {t!r}; valid: a finite time (s)")
        if t <= self._t0:
            return self._Z[0].copy() if self._k0 == 0 else self._row(self._k0), np.zeros(3), np.zeros(3)
        u = (t - self._t0) / self.step
        k = int(math.floor(u))
        frac = u - k
        if frac < 1e-9:  # on a grid node (up to rounding of t)
            self._extend_to(k)
            return self._row(k)
        if frac > 1.0 - 1e-9:
            self._extend_to(k + 1)
            return self._row(k + 1)
        self._extend_to(k + 1)
        j = k - self._k0
        if j < 0:
            raise ValueError(f"parameter 't' = {t!r} s is older than the kept history (from {self._t0 + self._k0 * self.step} s)")
        return hermite_quintic(t, self._t0 + k * self.step, self.step, self._Z[j], self._V[j], self._A[j],
                               self._Z[j + 1], self._V[j + 1], self._A[j + 1])

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at the non-decreasing times ``ts`` (s): the grid integrated up to the last of
        them, then one compiled evaluation (the Python integration: :meth:`sample` per time)."""
        if self._fast is None:
            return super().sample_many(ts)
        tv = np.ascontiguousarray(ts, dtype=float).reshape(-1)
        n = tv.size
        Z, Zd, Zdd = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        if n == 0:
            return Z, Zd, Zdd
        if not np.all(np.isfinite(tv)):
            raise ValueError(f"parameter 't' has value {tv.tolist()!r}; valid: finite times (s)")
        if tv[-1] > self._t0:
            u = (float(tv[-1]) - self._t0) / self.step
            k = int(math.floor(u))
            self._extend_to(k if u - k < 1e-9 else k + 1)
        bad = self._fast[0].flow_sample_many(self._fast[2], self._Z, self._V, self._A, self._k0, self._t0, tv, Z, Zd, Zdd)
        if bad >= 0:
            raise ValueError(f"parameter 't' = {float(tv[bad])!r} s is older than the kept history (from "
                             f"{self._t0 + self._k0 * self.step} s)")
        return Z, Zd, Zdd

    def _row(self, k: int):
        j = k - self._k0
        if j < 0:
            raise ValueError(f"time is older than the kept history (from {self._t0 + self._k0 * self.step} s)")
        return self._Z[j].copy(), self._V[j].copy(), self._A[j].copy()

    def grid(self, t_end: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The grid values up to t_end (s): times (K,), zeta, zeta_d, zeta_dd (K, 3)."""
        k = int(math.floor((t_end - self._t0) / self.step + 1e-9))
        self._extend_to(k)
        j = k - self._k0 + 1
        ts = self._t0 + (self._k0 + np.arange(j)) * self.step
        return ts, self._Z[:j].copy(), self._V[:j].copy(), self._A[:j].copy()
