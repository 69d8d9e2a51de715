"""The compiled closed loop of a study run: planner setpoints, PID controller, simulator step and the
run's metrics in one compiled call (:func:`study_loop`), no Python per control period.

Per control period k (t_k = k dt_ns ns), in the lockstep order of :mod:`pkm_tools.experiment.runs`
(the readable loop it is tested against, ``pkm sweep --loop python``):

1. the setpoint of t_k: the pose of the path (:func:`pkm_sim.compiled.chains.path_point`), the sliders'
   plan zeta_k (a table: fixed sliders, the gradient flow's grid (:mod:`pkm_sim.compiled.flow`) or an
   optimised profile, sampled on the control grid), inverse kinematics and the rates
   (:func:`~pkm_sim.compiled.chains.chain_rates`); a pose out of reach holds the last valid setpoint at
   rest, as :class:`pkm_planner.setpoints.Planner` does;
2. the controller of :class:`pkm_control.Controller`: the wrapped rotary error, the velocity error
   (or the backward difference), the derivative filter, :func:`pkm_sim.compiled.closed_loop.pid_update` with its
   clamps and anti-windup, the optional inverse-dynamics feed-forward
   (:func:`pkm_sim.compiled.inverse_dynamics.inverse_dynamics_kernel`), the effort limits, locked sliders at 0;
3. the disturbance wrench scheduled at t_k and one :func:`pkm_sim.compiled.step.step_kernel` period;
4. the metrics of :func:`pkm_tools.experiment.summary.run_summary`, accumulated per period (offsets
   ``M_*`` of the metrics vector): pose errors against the path, effort peaks and saturation, the
   inverse dynamics along the plan every ``id_stride`` periods, the type-II margin and the first sign
   change of det A of the plan and of the motion, the type-I indicator and the leg reach measure of
   the motion, the planned carriage speed, acceleration and stroke, the constraint residual.

Units: SI and rad.  Times of crossings are interpolated linearly between the samples, as there.
"""
from __future__ import annotations

import math

import numpy as np

from .chains import chain_ik, chain_rates, chain_rho, path_point
from .closed_loop import pid_update
from .inverse_dynamics import inverse_dynamics_kernel
from .jit import JIT, njit
from .layout import P_CG, P_SG, S0, ST_DETA, ST_Q, ST_QD, ST_RESG
from .numerics import wrap_angle
from .step import step_kernel
from .terms import normalized_det, type1_of_chain

__all__ = ["study_loop", "plan_setpoints", "METRICS", "M_SIZE", "GAIN_FIELDS", "DERIVATIVE_SOURCE_CODE"]

#: The metrics vector of :func:`study_loop`, by offset (NaN where a metric is undefined).
METRICS = (
    "status", "n_steps", "peak_position_error_m", "peak_orientation_error_rad", "final_position_error_m",
    "final_orientation_error_rad", "peak_torque_Nm", "peak_force_N", "peak_id_torque_Nm", "peak_id_force_N",
    "t_peak_id_torque_s", "min_type2_margin", "t_min_type2_margin_s", "final_type2_margin", "t_type2_crossing_s",
    "min_type2_margin_plan", "t_type2_crossing_plan_s", "final_actuator_error_rad", "final_actuator_error_m",
    "min_type1_indicator", "min_leg_reach", "peak_carriage_speed_m_s", "peak_carriage_acceleration_m_s2",
    "zeta_min_m", "zeta_max_m", "saturated_steps", "max_constraint_residual_m", "final_time_s", "invalid_steps",
    "t_first_invalid_s",
)
(M_STATUS, M_N, M_PEAK_POS, M_PEAK_ORI, M_FINAL_POS, M_FINAL_ORI, M_PEAK_TORQUE, M_PEAK_FORCE, M_PEAK_ID_TORQUE,
 M_PEAK_ID_FORCE, M_T_PEAK_ID, M_MIN_MARGIN, M_T_MIN_MARGIN, M_FINAL_MARGIN, M_T_CROSS, M_MIN_MARGIN_PLAN,
 M_T_CROSS_PLAN, M_FINAL_ACT_RAD, M_FINAL_ACT_M, M_MIN_TYPE1, M_MIN_LEG_REACH, M_PEAK_ZD, M_PEAK_ZDD, M_ZMIN,
 M_ZMAX, M_SAT, M_MAX_RES, M_FINAL_T, M_INVALID, M_T_INVALID) = range(len(METRICS))
M_SIZE = len(METRICS)
#: The columns of the gains table (6 channels x these) of :func:`study_loop` (units of the channel).
GAIN_FIELDS = ("p", "i", "d", "i_clamp_min", "i_clamp_max", "u_clamp_min", "u_clamp_max", "tracking_inverse",
               "filter_factor", "error_deadband")
#: ``derivative_source`` of :class:`pkm_control.ControllerConfig` as :func:`study_loop` codes it.
DERIVATIVE_SOURCE_CODE = {"velocity": 0, "difference": 1}
_G_P, _G_I, _G_D, _G_IMIN, _G_IMAX, _G_UMIN, _G_UMAX, _G_TT, _G_FA, _G_DB = range(len(GAIN_FIELDS))


@njit(**JIT)
def _plan_setpoint(w, path, branches, t, z, zd, zdd, X, q, qd, qdd):
    """The setpoint of t (s): X (9,) the path's pose, rates and accelerations; q, qd, qdd (12,) the
    planned state for the sliders z, zd, zdd (3,).  False where a chain cannot reach the pose or is at
    a type-I singularity (q, qd, qdd then undefined)."""
    path_point(path, t, X)
    ca = math.cos(X[2])
    sa = math.sin(X[2])
    for i in range(3):
        rx, ry = chain_rho(w, i, X[0], X[1], ca, sa, z[i])
        disc, th, be = chain_ik(w, rx, ry, branches[i])
        if disc < 0.0:
            return False
        ok, thd, bd, thdd, bdd = chain_rates(w, i, th, be, ca, sa, X[3], X[4], X[5], X[6], X[7], X[8], zd[i], zdd[i])
        if not ok:
            return False
        q[3 * i], q[3 * i + 1], q[3 * i + 2] = z[i], th, be
        qd[3 * i], qd[3 * i + 1], qd[3 * i + 2] = zd[i], thd, bd
        qdd[3 * i], qdd[3 * i + 1], qdd[3 * i + 2] = zdd[i], thdd, bdd
    for c in range(3):
        q[9 + c] = X[c]
        qd[9 + c] = X[3 + c]
        qdd[9 + c] = X[6 + c]
    return True


@njit(**JIT)
def plan_setpoints(w, path, branches, lo, hi, ts, Z, Zd, Zdd, X, q, qd, qdd, ok):
    """The setpoints of :class:`pkm_planner.setpoints.Planner` at the times ts (N,) (s) for the
    sliders' plan Z, Zd, Zdd (N, 3): X (N, 9) the path's pose, rates and accelerations, q, qd, qdd
    (N, 12) the planned states, ok (N,) False where a chain cannot reach the pose or is at a type-I
    singularity.  Returns -1, or the index of the first time whose sliders leave [lo, hi] (3,) (m) by
    more than the stroke tolerance (nothing is computed then)."""
    for k in range(ts.shape[0]):
        for i in range(3):
            if Z[k, i] < lo[i] - 1e-9 or Z[k, i] > hi[i] + 1e-9:
                return k
    for k in range(ts.shape[0]):
        ok[k] = _plan_setpoint(w, path, branches, ts[k], Z[k], Zd[k], Zdd[k], X[k], q[k], qd[k], qdd[k])
    return -1


@njit(**JIT)
def _plan_det(w, q):
    """det(A) / (l3^3 h) of the planned state q (12,)."""
    ca = math.cos(q[11])
    sa = math.sin(q[11])
    k = np.empty(9)
    for i in range(3):
        cb = math.cos(q[3 * i + 2])
        sb = math.sin(q[3 * i + 2])
        cag = ca * w[P_CG + i] - sa * w[P_SG + i]
        sag = sa * w[P_CG + i] + ca * w[P_SG + i]
        k[3 * i], k[3 * i + 1], k[3 * i + 2] = cb, sb, cb * cag + sb * sag
    return normalized_det(k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8])


@njit(**JIT)
def _crossing(t0, d0, t1, d1):
    """The linear interpolation of the sign change of d between (t0, d0) and (t1, d1), or NaN."""
    s0 = 1.0 if d0 > 0.0 else (-1.0 if d0 < 0.0 else 0.0)
    s1 = 1.0 if d1 > 0.0 else (-1.0 if d1 < 0.0 else 0.0)
    if s0 * s1 < 0.0:
        return t0 + (t1 - t0) * d0 / (d0 - d1)
    return math.nan


@njit(**JIT)
def _state_metrics(w, ws, path, t, m, first, prev, X):
    """Fold the simulated state in ws (at t, s) into the metrics m: pose errors against the path,
    type-II margin and det A crossing (prev: [t, det] of the last state), type-I indicator and leg
    reach measure, the constraint residual."""
    oq = S0 + ST_Q
    path_point(path, t, X)
    ep = math.hypot(ws[oq + 9] - X[0], ws[oq + 10] - X[1])
    eo = abs(wrap_angle(ws[oq + 11] - X[2]))
    det = ws[S0 + ST_DETA]
    margin = abs(det)
    leg = 1e300
    t1 = 1e300
    for i in range(3):
        th = ws[oq + 3 * i + 1]
        be = ws[oq + 3 * i + 2]
        sbt = math.sin(be - th)
        leg = min(leg, abs(sbt))
        t1 = min(t1, type1_of_chain(w, i, sbt, math.cos(be) * w[P_CG + i] + math.sin(be) * w[P_SG + i]))
    if first:
        m[M_PEAK_POS] = ep
        m[M_PEAK_ORI] = eo
        m[M_MIN_MARGIN] = margin
        m[M_T_MIN_MARGIN] = t
        m[M_MIN_TYPE1] = t1
        m[M_MIN_LEG_REACH] = leg
        m[M_MAX_RES] = ws[S0 + ST_RESG]
        m[M_T_CROSS] = math.nan
        prev[2] = math.nan  # the first exact zero of det A
    else:
        m[M_PEAK_POS] = max(m[M_PEAK_POS], ep)
        m[M_PEAK_ORI] = max(m[M_PEAK_ORI], eo)
        if margin < m[M_MIN_MARGIN]:
            m[M_MIN_MARGIN] = margin
            m[M_T_MIN_MARGIN] = t
        m[M_MIN_TYPE1] = min(m[M_MIN_TYPE1], t1)
        m[M_MIN_LEG_REACH] = min(m[M_MIN_LEG_REACH], leg)
        m[M_MAX_RES] = max(m[M_MAX_RES], ws[S0 + ST_RESG])
        if math.isnan(m[M_T_CROSS]):
            m[M_T_CROSS] = _crossing(prev[0], prev[1], t, det)
    if det == 0.0 and math.isnan(prev[2]):
        prev[2] = t
    prev[0] = t
    prev[1] = det
    m[M_FINAL_POS] = ep
    m[M_FINAL_ORI] = eo
    m[M_FINAL_MARGIN] = margin
    m[M_FINAL_T] = t


@njit(**JIT)
def study_loop(w, ws, path, branches, Z, Zd, Zdd, n, dt_ns, gains, aw, dsrc, ff_on, lim, active6, wrench, wfac,
               id_stride, m, q_final):
    """Run n control periods of dt_ns ns from the state loaded in ws (a :class:`pkm_sim.compiled.stepper.CompiledStepper`
    workspace of the simulated robot, at t = 0) and fill the metrics m (M_SIZE,) (see the module
    docstring; ``M_STATUS`` 0, or the step's status code where it failed).

    ``w``: a workspace of :func:`pkm_sim.compiled.layout.pack_params` of the model of planner and
    controller; ``path``: :func:`pkm_sim.compiled.chains.pack_path` rows; ``branches`` (3,) IK signs;
    ``Z``, ``Zd``, ``Zdd`` (n, 3) the sliders' plan at t_k (m, m/s, m/s^2); ``gains`` (6, 10) by
    :data:`GAIN_FIELDS`, ``aw`` (6,) :data:`pkm_sim.compiled.closed_loop.ANTIWINDUP_CODE`, ``dsrc``
    :data:`DERIVATIVE_SOURCE_CODE`, ``ff_on`` the feed-forward, ``lim`` (6,) effort limits (N m, N),
    ``active6`` (6,) 1.0 for the actuators that exist; ``wrench`` (3,) (N, N, N m) times ``wfac[k]``
    over period k; ``id_stride`` periods between the inverse-dynamics samples of the plan.  q_final
    (12,) receives the last state's q.  The first setpoint must be valid (the caller checks it)."""
    dt = dt_ns * 1e-9
    oq = S0 + ST_Q
    oqd = S0 + ST_QD
    X = np.zeros(9)
    q = np.zeros(12)
    qd = np.zeros(12)
    qdd = np.zeros(12)
    lv_q = np.zeros(12)
    pos = np.zeros(6)
    vel = np.zeros(6)
    acc = np.zeros(6)
    e = np.zeros(6)
    ed = np.zeros(6)
    e_prev = np.zeros(6)
    i_term = np.zeros(6)
    y = np.zeros(6)
    ff = np.zeros(6)
    eff_id = np.zeros(6)
    out = np.zeros(6)
    wr = np.zeros(3)
    prev = np.zeros(3)
    prev_plan = np.zeros(3)
    e_raw = np.zeros(6)
    act_err = np.zeros(6)
    for k in range(M_SIZE):
        m[k] = math.nan
    m[M_STATUS] = 0.0
    m[M_SAT] = 0.0
    m[M_INVALID] = 0.0
    peak_t = 0.0
    peak_f = 0.0
    peak_id_t = -1.0
    peak_id_f = -1.0
    zmin = math.inf
    zmax = -math.inf
    zd_peak = 0.0
    zdd_peak = 0.0
    any_active = False
    for j in range(3, 6):
        if active6[j] != 0.0:
            any_active = True
    _state_metrics(w, ws, path, 0.0, m, True, prev, X)
    first_plan_zero = math.nan
    done = 0
    have_valid = False
    for k in range(n):
        t = k * dt_ns * 1e-9
        # 1. planner
        if _plan_setpoint(w, path, branches, t, Z[k], Zd[k], Zdd[k], X, q, qd, qdd):
            have_valid = True
            for c in range(12):
                lv_q[c] = q[c]
            for j in range(3):
                pos[j], vel[j], acc[j] = q[3 * j + 1], qd[3 * j + 1], qdd[3 * j + 1]
                pos[3 + j], vel[3 + j], acc[3 + j] = q[3 * j], qd[3 * j], qdd[3 * j]
        else:
            if not have_valid:
                m[M_STATUS] = 7.0
                break
            m[M_INVALID] += 1.0
            if m[M_INVALID] == 1.0:
                m[M_T_INVALID] = t
            for c in range(12):
                q[c] = lv_q[c]
                qd[c] = 0.0
                qdd[c] = 0.0
            for j in range(6):
                vel[j] = 0.0
                acc[j] = 0.0
        # 2. controller (pkm_control.Controller.step)
        wrap = False
        for j in range(6):
            iq = 3 * j + 1 if j < 3 else 3 * (j - 3)
            e[j] = pos[j] - ws[oq + iq]
            ed[j] = vel[j] - ws[oqd + iq]
            e_raw[j] = e[j]
            if j < 3 and abs(e[j]) > math.pi:
                wrap = True
        if wrap:
            for j in range(3):
                if e[j] > math.pi or e[j] <= -math.pi:
                    e[j] = wrap_angle(e[j])
        for j in range(6):
            if active6[j] == 0.0:
                e[j] = 0.0
                ed[j] = 0.0
            ff[j] = 0.0
        if ff_on:
            if inverse_dynamics_kernel(w, q, qd, qdd, ff) != 0:
                for j in range(6):
                    ff[j] = 0.0
            else:
                finite = True
                for j in range(6):
                    if active6[j] == 0.0:
                        ff[j] = 0.0
                    if not math.isfinite(ff[j]):
                        finite = False
                if not finite:
                    for j in range(6):
                        ff[j] = 0.0
        sat_any = False
        for j in range(6):
            g = gains[j]
            if dsrc == 0:
                r = ed[j]
            elif k == 0:
                r = 0.0
            else:
                delta = e[j] - e_prev[j]
                if j < 3 and (delta > math.pi or delta <= -math.pi):
                    delta = wrap_angle(delta)
                r = delta / dt
            y[j] = r if k == 0 else y[j] + g[_G_FA] * (r - y[j])
            e_prev[j] = e[j]
            u, i_term[j], sat = pid_update(g[_G_P], g[_G_I], g[_G_D], e[j], y[j], max(g[_G_UMIN], -lim[j] - ff[j]),
                                           min(g[_G_UMAX], lim[j] - ff[j]), aw[j], dt, i_term[j], g[_G_IMIN], g[_G_IMAX],
                                           g[_G_TT], g[_G_DB])
            total = u + ff[j]
            out[j] = min(max(total, -lim[j]), lim[j])
            sat = sat or out[j] != total
            if active6[j] == 0.0:
                out[j] = 0.0
                sat = False
            sat_any = sat_any or sat
        # 3. disturbance and simulator
        for c in range(3):
            wr[c] = wfac[k] * wrench[c]
        st = step_kernel(ws, out, wr)
        if st != 0:
            m[M_STATUS] = st
            break
        done = k + 1
        for j in range(6):
            act_err[j] = e_raw[j]
        # 4. metrics of period k (its setpoint and effort) and of the state at t_k+1
        if sat_any:
            m[M_SAT] += 1.0
        for j in range(3):
            peak_t = max(peak_t, abs(out[j]))
            if active6[3 + j] != 0.0:
                peak_f = max(peak_f, abs(out[3 + j]))
                zmin = min(zmin, q[3 * j])
                zmax = max(zmax, q[3 * j])
                zd_peak = max(zd_peak, abs(vel[3 + j]))
                zdd_peak = max(zdd_peak, abs(acc[3 + j]))
        dplan = _plan_det(w, q)
        if k == 0:
            m[M_MIN_MARGIN_PLAN] = abs(dplan)
            m[M_T_CROSS_PLAN] = math.nan
        else:
            m[M_MIN_MARGIN_PLAN] = min(m[M_MIN_MARGIN_PLAN], abs(dplan))
            if math.isnan(m[M_T_CROSS_PLAN]):
                m[M_T_CROSS_PLAN] = _crossing(prev_plan[0], prev_plan[1], t, dplan)
        if dplan == 0.0 and math.isnan(first_plan_zero):
            first_plan_zero = t
        prev_plan[0] = t
        prev_plan[1] = dplan
        if k % id_stride == 0:
            if inverse_dynamics_kernel(w, q, qd, qdd, eff_id) != 0:
                rt = math.inf
                rf = math.inf
            else:
                rt = max(abs(eff_id[0]), abs(eff_id[1]), abs(eff_id[2]))
                rf = 0.0
                for j in range(3):
                    if active6[3 + j] != 0.0:
                        rf = max(rf, abs(eff_id[3 + j]))
            if rt > peak_id_t:
                peak_id_t = rt
                m[M_T_PEAK_ID] = t
            peak_id_f = max(peak_id_f, rf)
        _state_metrics(w, ws, path, (k + 1) * dt_ns * 1e-9, m, False, prev, X)
    m[M_N] = done
    if math.isnan(m[M_T_CROSS]) and not math.isnan(prev[2]):
        m[M_T_CROSS] = prev[2]
    if done > 0:
        if math.isnan(m[M_T_CROSS_PLAN]) and not math.isnan(first_plan_zero):
            m[M_T_CROSS_PLAN] = first_plan_zero
        m[M_PEAK_TORQUE] = peak_t
        m[M_PEAK_FORCE] = peak_f if any_active else math.nan
        m[M_PEAK_ID_TORQUE] = peak_id_t
        m[M_PEAK_ID_FORCE] = peak_id_f if any_active else math.nan
        m[M_PEAK_ZD] = zd_peak if any_active else math.nan
        m[M_PEAK_ZDD] = zdd_peak if any_active else math.nan
        m[M_ZMIN] = zmin if any_active else math.nan
        m[M_ZMAX] = zmax if any_active else math.nan
        ar = 0.0
        am = 0.0
        for j in range(6):
            if j < 3:
                ar = max(ar, abs(wrap_angle(act_err[j])))
            elif active6[j] != 0.0:
                am = max(am, abs(act_err[j]))
        m[M_FINAL_ACT_RAD] = ar
        m[M_FINAL_ACT_M] = am if any_active else math.nan
    else:
        m[M_MIN_MARGIN_PLAN] = math.nan
        m[M_FINAL_ACT_RAD] = math.nan
        m[M_FINAL_ACT_M] = math.nan
    for c in range(12):
        q_final[c] = ws[oq + c]
    return int(m[M_STATUS])
