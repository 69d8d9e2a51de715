"""The joint-space controller: one PID per actuator (paper section 4, Table 3), optional
inverse-dynamics feed-forward, effort saturation from the robot description.

Actuator order (eq. 8): ``[theta1 theta2 theta3 zeta1 zeta2 zeta3]``; efforts in N m for
theta, N for zeta.  The error is setpoint minus measured actuator position, wrapped to
(-pi, pi] for the rotary actuators (IK returns wrapped angles, so a planned theta can
jump by 2 pi).  The derivative acts on the velocity error (setpoint velocity minus
measured velocity, ``derivative_source = "velocity"``, default) or on the backward
difference of the error (``"difference"``).  Locked sliders (RRR chains) output 0.

With ``feedforward`` on, the command is ``tau = ID(q*, qd*, qdd*) + PID`` where ID is
:func:`pkm_sim.dynamics.inverse_dynamics` at the planned full state (no external wrench:
a disturbance is unknown to the controller).  The total is clamped to
``robot.effort_limits``; the PID sees the clamp through its command bounds, so its
anti-windup acts on the total (``saturated`` in the diagnostics).

Sampling: the default control period is 0.2 ms.  The Table 3 rotary D = 12.3 N m s/rad
is unstable when sampled at 1 kHz on the lightest rotary mode (about 5e-3 kg m^2: the
velocity loop multiplies by 1 - D dt / J = -1.46 per sample); see
``STABLE_1KHZ_GAINS`` for gains that are stable at 1 kHz.

Setpoints are limited to what the robot can do before the PID sees them
(:meth:`Controller.limit_setpoint`): a slider setpoint beyond the stroke of the robot
description is clamped to it (its velocity zeroed), a rotary setpoint beyond
``THETA_SETPOINT_LIMIT`` (a bug upstream: the rotary joints turn within one revolution) is
wrapped to (-pi, pi], and a non-finite setpoint is replaced by the last valid one (at rest),
so the controller always answers at once.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pkm_sim.compiled.fallback import compiled_inverse_dynamics
from pkm_sim.numerics import wrap_angle
from pkm_sim.params import flatten_params, load_node_parameters
from pkm_sim.robot import ACTUATOR_NAMES, RobotDescription, load_robot

from .pid import ANTIWINDUP_STRATEGIES, PidGains, VectorPid, validate_gain

__all__ = [
    "THETA_SETPOINT_LIMIT", "ActuatorGains", "ControllerConfig", "ControllerDiagnostics", "Controller",
    "TABLE3_ROTARY", "TABLE3_LINEAR", "STABLE_1KHZ_GAINS", "DEFAULT_CONTROL_PERIOD",
    "wrap_angle", "load_controller_config",
]

#: s, default control period (5 kHz): the Table 3 gains are unstable sampled at 1 kHz.
DEFAULT_CONTROL_PERIOD = 2e-4
DERIVATIVE_SOURCES = ("velocity", "difference")
#: The numeric PID parameters of a group (control_toolbox's PidROS names, but the filter: ours).
GAIN_KEYS = ("p", "i", "d", "i_clamp_min", "i_clamp_max", "u_clamp_min", "u_clamp_max",
             "tracking_time_constant", "derivative_filter_time_constant", "error_deadband")


@dataclass
class ActuatorGains:
    """PID gains for one actuator type.

    Rotary: p N m/rad, i N m/(rad s), d N m s/rad, clamps N m.
    Linear: p N/m, i N/(m s), d N s/m, clamps N.
    tracking_time_constant (s, back-calculation; 0 = sqrt(d/i)),
    derivative_filter_time_constant (s, 0 = no filter),
    error_deadband (rad | m: smaller errors do not integrate; 0 = off),
    antiwindup_strategy (none | back_calculation | conditional_integration).
    """

    p: float
    i: float
    d: float
    i_clamp_min: float = -math.inf
    i_clamp_max: float = math.inf
    u_clamp_min: float = -math.inf
    u_clamp_max: float = math.inf
    tracking_time_constant: float = 0.0
    derivative_filter_time_constant: float = 0.0
    error_deadband: float = 0.0
    antiwindup_strategy: str = "conditional_integration"

    def validate(self, prefix: str) -> None:
        for k in GAIN_KEYS:
            setattr(self, k, validate_gain(f"{prefix}.{k}", getattr(self, k)))
        if self.antiwindup_strategy not in ANTIWINDUP_STRATEGIES:
            raise ValueError(f"parameter '{prefix}.antiwindup_strategy' has value {self.antiwindup_strategy!r}; "
                             f"valid: one of {list(ANTIWINDUP_STRATEGIES)}")
        for lo, hi in (("i_clamp_min", "i_clamp_max"), ("u_clamp_min", "u_clamp_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise ValueError(
                    f"parameters {prefix}.{lo} = {getattr(self, lo)!r} and {prefix}.{hi} = {getattr(self, hi)!r}; "
                    f"valid: {lo} <= {hi}"
                )

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {k: float(getattr(self, k)) for k in GAIN_KEYS}
        d["antiwindup_strategy"] = self.antiwindup_strategy
        return d


#: Paper Table 3, rotary actuators: P N m/rad, I N m/(rad s), D N m s/rad.
TABLE3_ROTARY = ActuatorGains(p=113.4, i=46.7, d=12.3)
#: Paper Table 3, linear actuators: P N/m, I N/(m s), D N s/m.
TABLE3_LINEAR = ActuatorGains(p=3360.0, i=8774.0, d=218.0)
#: Gains stable at 1 kHz (realtime mode): rotary D lowered to 3.0 N m s/rad so that
#: D dt / J = 0.6 on a 5e-3 kg m^2 mode (1.0 on 3e-3); the linear Table 3 gains are
#: stable at 1 kHz already (D dt / m = 0.36 on the 0.6 kg carriage).
STABLE_1KHZ_GAINS = {
    "rotary": ActuatorGains(p=113.4, i=46.7, d=3.0),
    "linear": ActuatorGains(p=3360.0, i=8774.0, d=218.0),
}


@dataclass
class ControllerConfig:
    """Parameters of :class:`Controller` (flat names as in ``config/controller.yaml``)."""

    rotary: ActuatorGains = field(default_factory=lambda: ActuatorGains(**TABLE3_ROTARY.to_dict()))
    linear: ActuatorGains = field(default_factory=lambda: ActuatorGains(**TABLE3_LINEAR.to_dict()))
    derivative_source: str = "velocity"
    feedforward: bool = False
    control_period: float = DEFAULT_CONTROL_PERIOD  # s

    def validate(self) -> None:
        self.rotary.validate("rotary")
        self.linear.validate("linear")
        if self.derivative_source not in DERIVATIVE_SOURCES:
            raise ValueError(
                f"parameter 'derivative_source' has value {self.derivative_source!r}; valid: one of {list(DERIVATIVE_SOURCES)}"
            )
        if not isinstance(self.feedforward, (bool, np.bool_)):
            raise ValueError(f"parameter 'feedforward' has value {self.feedforward!r}; valid: true or false")
        cp = self.control_period
        if isinstance(cp, bool) or not isinstance(cp, (int, float)) or not (math.isfinite(cp) and 0.0 < cp <= 0.1):
            raise ValueError(f"parameter 'control_period' has value {cp!r}; valid: a period in (0, 0.1] s")
        self.control_period = float(cp)

    # --- flat parameters ----------------------------------------------------
    def to_params(self) -> dict[str, Any]:
        """Flat parameters: ``rotary.p``, ..., ``linear.antiwindup_strategy``, ``feedforward``, ``control_period``."""
        out: dict[str, Any] = {}
        for t in ("rotary", "linear"):
            for k, v in getattr(self, t).to_dict().items():
                out[f"{t}.{k}"] = v
        out.update(derivative_source=self.derivative_source,
                   feedforward=bool(self.feedforward), control_period=self.control_period)
        return out

    def with_params(self, params: Mapping[str, Any], ignore: tuple[str, ...] = ()) -> "ControllerConfig":
        """A validated copy with the given flat (``rotary.p``) or nested parameters changed.

        ``robot``, ``use_sim_time`` and the keys in ``ignore`` are skipped; other unknown keys raise.
        """
        skip = {"robot", "use_sim_time", *ignore}
        flat = {k: v for k, v in flatten_params(params).items() if k not in skip}
        valid = set(self.to_params())
        unknown = set(flat) - valid
        if unknown:
            raise ValueError(f"unknown controller parameter(s) {sorted(unknown)}; valid: {sorted(valid)}")
        cfg = ControllerConfig(
            rotary=ActuatorGains(**self.rotary.to_dict()), linear=ActuatorGains(**self.linear.to_dict()),
            derivative_source=self.derivative_source,
            feedforward=self.feedforward, control_period=self.control_period,
        )
        for k, v in flat.items():
            if k.endswith(".antiwindup_strategy"):
                getattr(cfg, k.split(".", 1)[0]).antiwindup_strategy = v  # checked by validate()
            elif "." in k:
                t, g = k.split(".", 1)
                if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                    raise ValueError(f"parameter {k!r} has value {v!r}; valid: a number")
                setattr(getattr(cfg, t), g, float(v))
            else:
                setattr(cfg, k, v)
        cfg.validate()
        return cfg

    @classmethod
    def from_params(cls, params: Mapping[str, Any], ignore: tuple[str, ...] = ()) -> "ControllerConfig":
        """Defaults (Table 3, 0.2 ms) overridden by ``params`` (see :meth:`with_params`)."""
        return cls().with_params(params, ignore)


def load_controller_config(path: str | Path, node: str = "/controller") -> tuple[ControllerConfig, str | None]:
    """(config, robot name or None) of a controller parameter file (``config/controller.yaml``) for node ``node``."""
    params = load_node_parameters(path, node, "controller parameter file")
    return ControllerConfig.from_params(params), params.get("robot")


@dataclass
class ControllerDiagnostics:
    """Per-actuator record of one step, each field ``(6,)`` in actuator order (N m / N, rad / m)."""

    setpoint: np.ndarray
    measured: np.ndarray
    error: np.ndarray
    p_term: np.ndarray
    i_term: np.ndarray
    d_term: np.ndarray
    ff_term: np.ndarray
    output: np.ndarray
    saturated: np.ndarray
    feedforward_ok: bool = True  #: False when the feed-forward could not be computed (then 0)

    def records(self) -> list[dict[str, Any]]:
        """One dict per actuator (name, setpoint, measured, error, p, i, d, ff, output, saturated)."""
        return [
            dict(name=n, setpoint=float(self.setpoint[j]), measured=float(self.measured[j]),
                 error=float(self.error[j]), p=float(self.p_term[j]), i=float(self.i_term[j]),
                 d=float(self.d_term[j]), ff=float(self.ff_term[j]), output=float(self.output[j]),
                 saturated=bool(self.saturated[j]))
            for j, n in enumerate(ACTUATOR_NAMES)
        ]


#: rad, |theta| setpoints beyond this are wrapped to (-pi, pi] and reported (2 pi: within one turn
#: either way of zero a setpoint is taken as it is; the error is wrapped in any case).
THETA_SETPOINT_LIMIT = 2.0 * math.pi


class Controller:
    """Per-actuator PID + optional inverse-dynamics feed-forward for one robot.

    ``step`` is called once per control period with the setpoint and the measured
    actuator positions and velocities (actuator order) and returns the efforts.
    Parameter changes (:meth:`set_parameters`) are validated at once (ValueError naming the
    parameter and the valid range) and take effect at the next step.
    """

    def __init__(self, robot: RobotDescription | str, config: ControllerConfig | None = None) -> None:
        self.robot = load_robot(robot) if not isinstance(robot, RobotDescription) else robot
        self.config = ControllerConfig() if config is None else config
        self.config.validate()
        self.limits = np.asarray(self.robot.effort_limits, dtype=float)
        self.rotary = np.array([True, True, True, False, False, False])
        #: (6,) True for actuators that exist (locked sliders do not).
        self.active = np.concatenate([np.ones(3, bool), ~np.asarray(self.robot.locked, bool)])
        self._locked6 = ~self.active
        self._any_locked = bool(np.any(self._locked6))
        self._pid = VectorPid(self._gains(self.config), self.config.control_period)
        self._pending_cfg: ControllerConfig | None = None
        self.diagnostics: ControllerDiagnostics | None = None
        #: (6,) m, rad: [lower, upper] of the slider setpoints (the stroke; active sliders only)
        zl = np.asarray(self.robot.zeta_limits, dtype=float)
        self._sp_lo = np.concatenate([np.full(3, -np.inf), np.where(self.active[3:], zl[:, 0], -np.inf)])
        self._sp_hi = np.concatenate([np.full(3, np.inf), np.where(self.active[3:], zl[:, 1], np.inf)])
        self._last_valid_sp: np.ndarray | None = None
        self._id_terms: Any = None  # the compiled eq. 20 (InverseDynamics), False: the numpy reference
        if self.config.feedforward:  # load the kernels now, not in the first control period
            self._id_terms = compiled_inverse_dynamics(self.robot) or False

    @property
    def dt(self) -> float:
        """s, control period."""
        return self.config.control_period

    @property
    def pid(self) -> VectorPid:
        """The six PIDs (actuator order) with the gains in effect (locked sliders: zero gains)."""
        return self._pid

    def _gains(self, cfg: ControllerConfig) -> PidGains:
        rows = [cfg.rotary] * 3 + [cfg.linear] * 3
        g = PidGains(
            **{k: np.array([getattr(r, k) for r in rows], dtype=float) for k in PidGains.array_fields()},
            antiwindup_strategy=tuple(r.antiwindup_strategy for r in rows),
            names=tuple(f"{'rotary' if j < 3 else 'linear'}[{ACTUATOR_NAMES[j]}]" for j in range(6)),
        )
        # a locked slider has no actuator: zero gains keep its (unused) channel at rest
        for k in ("p", "i", "d"):
            getattr(g, k)[~self.active] = 0.0
        return g

    def set_parameters(self, params: Mapping[str, Any]) -> None:
        """Change parameters (flat ``rotary.p`` / nested); validated now, applied at the next step.

        ``control_period`` cannot change while running (it sets the discretisation): ValueError.
        """
        base = self._pending_cfg or self.config
        cfg = base.with_params(params)
        if cfg.control_period != self.config.control_period:
            raise ValueError(
                f"parameter 'control_period' has value {cfg.control_period!r}; it cannot change at run time "
                f"(valid: {self.config.control_period!r} s; create a new Controller)"
            )
        self._pid.set_gains(self._gains(cfg))
        if cfg.feedforward and self._id_terms is None:
            self._id_terms = compiled_inverse_dynamics(self.robot) or False
        self._pending_cfg = cfg

    def reset(self) -> None:
        """Zero the PID states (integral, derivative filter, previous error)."""
        self._pid.reset()
        self.diagnostics = None
        self._last_valid_sp = None

    def limit_setpoint(self, position: Any, velocity: Any, measured_position: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, str]:
        """The setpoint (6,) position and velocity (actuator order) limited to the robot, and why
        ("" when it was used as given).

        Non-finite values or a wrong length: the last valid setpoint position, at rest (before
        any, the measured position ``measured_position``).  Sliders beyond the stroke: clamped
        to [-stroke/2, stroke/2] of the robot description, their velocity set to 0.  Rotary
        setpoints with |theta| > THETA_SETPOINT_LIMIT: wrapped to (-pi, pi].
        """
        xs = np.array(position, dtype=float).reshape(-1)
        vs = np.array(velocity, dtype=float).reshape(-1)
        if xs.shape != (6,) or vs.shape != (6,) or not math.isfinite(float(xs.sum() + vs.sum())):
            held = self._last_valid_sp
            held = np.asarray(measured_position, dtype=float).copy() if held is None else held.copy()
            return held, np.zeros(6), (f"setpoint {xs.tolist()} / velocity {vs.tolist()} is not 6 finite numbers "
                                       f"each: holding {held.tolist()} at rest")
        why = []
        out = (xs < self._sp_lo) | (xs > self._sp_hi)
        if out.any():
            names = [ACTUATOR_NAMES[j] for j in np.flatnonzero(out)]
            why.append(f"{', '.join(f'{n} = {xs[ACTUATOR_NAMES.index(n)]:g} m' for n in names)} beyond the stroke "
                       f"[{self._sp_lo[3:][self.active[3:]].min():g}, {self._sp_hi[3:][self.active[3:]].max():g}] m: "
                       "clamped")
            xs = np.minimum(np.maximum(xs, self._sp_lo), self._sp_hi)
            vs[out] = 0.0
        big = np.abs(xs[:3]) > THETA_SETPOINT_LIMIT
        if big.any():
            why.append(f"{', '.join(f'{ACTUATOR_NAMES[j]} = {xs[j]:g} rad' for j in np.flatnonzero(big))} beyond "
                       f"+-{THETA_SETPOINT_LIMIT:g} rad: wrapped to (-pi, pi]")
            xs[:3] = np.where(big, wrap_angle(xs[:3]), xs[:3])
        self._last_valid_sp = xs.copy()
        return xs, vs, "; ".join(why)

    def feedforward(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Inverse-dynamics efforts (6,) (N m, N) for the planned state q, qd, qdd (12,) (eq. 14
        order, m, rad and rates), 0 on locked sliders.

        Eq. 20 with M, b and G from the compiled kernels (:mod:`pkm_sim.compiled.inverse_dynamics`, one call instead
        of three numpy ones); :meth:`feedforward_reference` is the readable numpy path (equal to
        rounding), and the one used, with one warning per process, where numba cannot be imported.
        A singular G_kc (type-II singularity) raises
        as there.
        """
        if self._id_terms is None:
            self._id_terms = compiled_inverse_dynamics(self.robot) or False
        if self._id_terms is False:
            return self.feedforward_reference(q, qd, qdd)
        tau = self._id_terms.efforts(q, qd, qdd)
        return np.where(self.active, tau, 0.0)

    def feedforward_reference(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """:meth:`feedforward` by :func:`pkm_sim.dynamics.inverse_dynamics` (numpy)."""
        from pkm_sim.dynamics import IllConditionedWarning, inverse_dynamics

        with warnings.catch_warnings():
            # near a type-II singularity the values are large but finite; saturation handles them
            warnings.simplefilter("ignore", IllConditionedWarning)
            tau = np.asarray(inverse_dynamics(self.robot, q, qd, qdd, np.zeros(3)), dtype=float)
        tau = np.where(self.active, tau, 0.0)
        return tau

    def step(
        self,
        setpoint_position: np.ndarray,
        setpoint_velocity: np.ndarray,
        measured_position: np.ndarray,
        measured_velocity: np.ndarray,
        q: np.ndarray | None = None,
        qd: np.ndarray | None = None,
        qdd: np.ndarray | None = None,
    ) -> np.ndarray:
        """Efforts (6,) for one control period (actuator order, N m / N).

        setpoint_position/velocity, measured_position/velocity: (6,) actuator order (rad, m;
        rad/s, m/s).  q, qd, qdd: the planned full state (12,) for the feed-forward (ignored
        when it is off; without them it is 0 and ``feedforward_ok`` False).
        """
        if self._pending_cfg is not None:
            self.config = self._pending_cfg
            self._pending_cfg = None
        xs = np.asarray(setpoint_position, dtype=float)
        vs = np.asarray(setpoint_velocity, dtype=float)
        xm = np.asarray(measured_position, dtype=float)
        vm = np.asarray(measured_velocity, dtype=float)
        # one cheap test on the hot path (a NaN or inf anywhere makes the sum non-finite)
        if (xs.shape != (6,) or vs.shape != (6,) or xm.shape != (6,) or vm.shape != (6,)
                or not math.isfinite(float(xs.sum() + vs.sum() + xm.sum() + vm.sum()))):
            for name, a in (("setpoint_position", xs), ("setpoint_velocity", vs),
                            ("measured_position", xm), ("measured_velocity", vm)):
                if a.shape != (6,) or not np.all(np.isfinite(a)):
                    raise ValueError(f"parameter {name!r} has value {a.tolist()}; valid: 6 finite numbers (actuator order)")
        e = xs - xm
        if abs(e[0]) > math.pi or abs(e[1]) > math.pi or abs(e[2]) > math.pi:
            e[:3] = wrap_angle(e[:3])
        ed = vs - vm
        if self._any_locked:
            e[self._locked6] = 0.0
            ed[self._locked6] = 0.0
        ff = np.zeros(6)
        ff_ok = True
        if self.config.feedforward and (q is None or qd is None or qdd is None):
            ff_ok = False  # a setpoint without the planned full state (a JointTrajectory): the PID alone
        elif self.config.feedforward:
            try:
                ff = self.feedforward(q, qd, qdd)
                if not np.all(np.isfinite(ff)):
                    raise FloatingPointError("non-finite inverse dynamics")
            except (ArithmeticError, RuntimeError, ValueError, np.linalg.LinAlgError):
                # at a type-II singularity the inverse dynamics has no solution: no feed-forward
                ff = np.zeros(6)
                ff_ok = False
        lim = self.limits
        if self.config.derivative_source == "velocity":
            u_pid = self._pid.compute(e, ed, u_min=-lim - ff, u_max=lim - ff)
        else:
            delta = e - self._pid.previous_error
            delta[:3] = wrap_angle(delta[:3])
            u_pid = self._pid.compute(e, None, u_min=-lim - ff, u_max=lim - ff, error_delta=delta)
        total = u_pid + ff
        out = np.minimum(np.maximum(total, -lim), lim)
        sat = self._pid.saturated | (out != total)
        if self._any_locked:
            out[self._locked6] = 0.0
            sat[self._locked6] = False
        self.diagnostics = ControllerDiagnostics(
            setpoint=xs, measured=xm, error=e,
            p_term=self._pid.p_term.copy(), i_term=self._pid.i_term_used.copy(), d_term=self._pid.d_term.copy(),
            ff_term=ff, output=out, saturated=sat, feedforward_ok=ff_ok,
        )
        return out

    def step_setpoint(self, setpoint: Any, measured_position: np.ndarray, measured_velocity: np.ndarray) -> np.ndarray:
        """:meth:`step` with a :class:`pkm_planner.setpoints.Setpoint` (fields position, velocity, q, qd, qdd)."""
        return self.step(setpoint.position, setpoint.velocity, measured_position, measured_velocity,
                         setpoint.q, setpoint.qd, setpoint.qdd)
