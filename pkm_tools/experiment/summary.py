"""Per-run figures of merit and the files ``summary.json`` / ``summary.md``.

Every number is computed from a :class:`~pkm_tools.experiment.record.RunRecord`
(the ROS-free core run or the time series read back from the ROS run's bag),
so the two modes give the same summary when the nodes do not change the physics.

Keys of one run (SI units and radians):

``configuration``, ``planner``, ``feedforward``, ``completed``;
``peak_position_error_m`` / ``final_position_error_m``: max over the run / value at
the end of |[x, y] - [x*, y*]| (actual minus the path);
``peak_orientation_error_rad`` / ``final_orientation_error_rad``: the same for
|wrap(alpha - alpha*)|;
``peak_torque_Nm`` / ``peak_force_N``: max |applied effort| of the rotary /
active linear actuators (``None`` when the robot has no active slider);
``peak_id_torque_Nm`` / ``peak_id_force_N`` with ``id_time_step_s``: max |inverse
dynamics| (eq. 20, no external wrench) of the planned motion sampled every
``id_time_step_s``: near a type-II singularity it diverges like 1/|t - t_c|, so
the peak depends on that grid (docs/model.md, item 8);
``min_type2_margin`` and ``t_min_type2_margin_s``: min of |det(A)|/(l3^3 h) of the
actual state and when; ``bag``: path of the run's bag (``None`` for ``--no-ros``).

Additional keys: ``run``, ``mode``, ``t_type2_crossing_s`` (first sign change of
det(A) of the actual state, ``None`` if none), ``min_type2_margin_plan`` (along
the plan, on the control grid), ``min_type1_indicator`` (actual state; the type-I indicator of
:func:`pkm_sim.kinematics.type1_indicator`, from the rank of B: zero where a row of B vanishes),
``min_leg_reach`` (actual state; min |sin(beta_i - theta_i)|, zero where a leg is stretched or
folded: the reach limit, a type-I singularity only for a chain without an active slider),
``peak_carriage_acceleration_m_s2`` and ``peak_carriage_speed_m_s`` (planned
sliders), ``zeta_min_m`` / ``zeta_max_m`` (planned), ``saturated_steps`` (control
periods with a clamped output), ``max_constraint_residual_m``, ``duration_s``,
``control_period_s``, ``final_time_s``, ``n_steps``, ``error``, ``wall_time_s``.
``wall_time_s``, ``bag``, ``mode``, ``info`` (how the run went on this machine) and ``error``
(the words of why a run stopped; ``completed`` and ``final_time_s`` say whether and when) are the
keys that are not properties of the physics (:data:`NON_PHYSICS_KEYS`).
"""
from __future__ import annotations

import json
import math
import platform
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from pkm_sim import dynamics as dy
from pkm_sim import kinematics as kin
from pkm_sim.errors import SingularConfigurationError
from pkm_sim.kinematics import wrap_angle
from pkm_sim.robot import BETA_IDX, THETA_IDX, RobotDescription

from .record import RunRecord
from .spec import RunSpec

__all__ = [
    "REQUIRED_KEYS", "NON_PHYSICS_KEYS", "run_summary", "inverse_dynamics_along_plan", "assembly_mode_changed",
    "write_summary", "summary_markdown", "load_summary", "workspace_markdown",
]

#: Keys every run entry has.
REQUIRED_KEYS: tuple[str, ...] = (
    "configuration", "planner", "feedforward", "completed",
    "peak_position_error_m", "peak_orientation_error_rad",
    "final_position_error_m", "final_orientation_error_rad",
    "peak_torque_Nm", "peak_force_N", "peak_id_torque_Nm", "id_time_step_s",
    "min_type2_margin", "t_min_type2_margin_s", "bag",
)
#: Keys that depend on the machine, the mode or the output folder, not on the physics.
NON_PHYSICS_KEYS: frozenset[str] = frozenset({"wall_time_s", "bag", "mode", "info", "error"})


def _f(x: Any) -> float | None:
    """A JSON-safe float: None for NaN/inf (never a silent NaN in the files)."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def inverse_dynamics_along_plan(
    robot: RobotDescription, record: RunRecord, stride: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Efforts (M, 6) of eq. 20 along the plan every ``stride`` control periods, their times (M,) s,
    and cond(G_kc) (M,).  No external wrench.  An exactly singular G_kc gives a row of inf."""
    k = dy.model_constants(robot)
    idx = np.arange(0, record.n_steps, stride)
    eff = np.empty((idx.size, 6))
    cond = np.empty(idx.size)
    for j, i in enumerate(idx):
        try:
            res = dy.inverse_dynamics_full(k, record.plan_q[i], record.plan_qd[i], record.plan_qdd[i])
            eff[j], cond[j] = res.effort, res.cond_Gkc
        except SingularConfigurationError:
            eff[j], cond[j] = np.inf, np.inf
    return record.t[idx], eff, cond


def _first_crossing(t: np.ndarray, d: np.ndarray) -> float | None:
    """Time of the first sign change of ``d`` (linear interpolation), s."""
    s = np.sign(d)
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    if idx.size == 0:
        zero = np.flatnonzero(d == 0.0)
        return float(t[zero[0]]) if zero.size else None
    i = int(idx[0])
    return float(t[i] + (t[i + 1] - t[i]) * d[i] / (d[i] - d[i + 1]))


def run_summary(spec: RunSpec, robot: RobotDescription, record: RunRecord) -> dict[str, Any]:
    """The summary entry of one run (see the module docstring for the keys)."""
    active = ~np.asarray(robot.locked, dtype=bool)
    n = record.n_steps
    pos_err = np.hypot(*(record.pose[:, :2] - record.pose_desired[:, :2]).T)
    ori_err = np.abs(wrap_angle(record.pose[:, 2] - record.pose_desired[:, 2]))
    eff = record.effort
    t_id, id_eff, _ = inverse_dynamics_along_plan(robot, record, spec.id_stride)
    i_min = int(np.argmin(record.type2_margin))
    type1 = kin.type1_indicator(robot, record.q[:, THETA_IDX], record.q[:, BETA_IDX])  # the rank of B
    leg_reach = kin.leg_reach_indicator(record.q[:, THETA_IDX], record.q[:, BETA_IDX])  # legs stretched / folded
    zp = record.zeta_planned[:, active]
    zdd = record.setpoint_acceleration[:, 3:][:, active]
    zd = record.setpoint_velocity[:, 3:][:, active]
    plan_margin = _plan_margin(robot, record)
    changed, n_modes = assembly_mode_changed(robot, record.q[-1], record.pose[-1], record.pose_desired[-1])
    act_err = np.full(6, np.nan)
    if n:
        from pkm_sim.robot import ACTUATOR_IDX

        act_err = record.setpoint_position[-1] - record.q[-2][ACTUATOR_IDX]
        act_err[:3] = wrap_angle(act_err[:3])
    entry: dict[str, Any] = {
        "run": spec.name,
        "configuration": spec.configuration,
        "planner": spec.planner,
        "feedforward": bool(spec.feedforward),
        "completed": bool(record.completed),
        "mode": record.mode,
        "peak_position_error_m": _f(pos_err.max()),
        "peak_orientation_error_rad": _f(ori_err.max()),
        "final_position_error_m": _f(pos_err[-1]),
        "final_orientation_error_rad": _f(ori_err[-1]),
        "peak_torque_Nm": _f(np.abs(eff[:, :3]).max()) if n else None,
        "peak_force_N": _f(np.abs(eff[:, 3:][:, active]).max()) if (n and active.any()) else None,
        "peak_id_torque_Nm": _f(np.abs(id_eff[:, :3]).max()) if t_id.size else None,
        "peak_id_force_N": _f(np.abs(id_eff[:, 3:][:, active]).max()) if (t_id.size and active.any()) else None,
        "t_peak_id_torque_s": _f(t_id[int(np.argmax(np.abs(id_eff[:, :3]).max(axis=1)))]) if t_id.size else None,
        "id_time_step_s": float(spec.id_time_step),
        "min_type2_margin": _f(record.type2_margin[i_min]),
        "t_min_type2_margin_s": _f(record.t[i_min]),
        "final_type2_margin": _f(record.type2_margin[-1]),
        "t_type2_crossing_s": _first_crossing(record.t, record.det_A_normalized),
        "min_type2_margin_plan": _f(plan_margin.min()) if plan_margin.size else None,
        "t_type2_crossing_plan_s": _first_crossing(record.t[:n], _plan_det(robot, record)) if n else None,
        "final_actuator_error_rad": _f(np.abs(act_err[:3]).max()),
        "final_actuator_error_m": _f(np.abs(act_err[3:][active]).max()) if active.any() else None,
        "assembly_mode_changed": changed,
        "n_assembly_modes_final": n_modes,
        "min_type1_indicator": _f(type1.min()),
        "min_leg_reach": _f(leg_reach.min()),
        "peak_carriage_speed_m_s": _f(np.abs(zd).max()) if zd.size else None,
        "peak_carriage_acceleration_m_s2": _f(np.abs(zdd).max()) if zdd.size else None,
        "zeta_min_m": _f(zp.min()) if zp.size else None,
        "zeta_max_m": _f(zp.max()) if zp.size else None,
        "saturated_steps": int(np.count_nonzero(record.saturated.any(axis=1))),
        "max_constraint_residual_m": _f(record.constraint_residual.max()),
        "duration_s": float(spec.duration),
        "control_period_s": float(spec.control_period),
        "final_time_s": float(record.t[-1]),
        "n_steps": int(n),
        "error": record.error,
        "notes": list(record.notes),
        "planner_params": dict(record.planner_params),
        "wall_time_s": float(record.wall_time_s),
        "info": record.info,
        "bag": record.bag,
    }
    return entry


def _plan_det(robot: RobotDescription, record: RunRecord) -> np.ndarray:
    """det(A)/(l3^3 h) along the plan (N,)."""
    q = record.plan_q
    if q.shape[0] == 0:
        return np.zeros(0)
    A, _ = kin.jacobian_matrices_batch(robot, q[:, 9:12], q[:, THETA_IDX], q[:, BETA_IDX])
    return np.linalg.det(A) / robot.det_scale


def _plan_margin(robot: RobotDescription, record: RunRecord) -> np.ndarray:
    return np.abs(_plan_det(robot, record))


def assembly_mode_changed(robot: RobotDescription, q: np.ndarray, pose: np.ndarray, pose_desired: np.ndarray,
                          count: bool = True) -> tuple[bool | None, int | None]:
    """Is the final platform pose ``pose`` (of the final state q (12,)) in another assembly mode than the
    desired end pose ``pose_desired``, for the final actuator positions?  (All modes of the actual
    actuators; the one nearest the actual pose vs the one nearest the desired pose, by the distance
    |d(x, y)| / h + |d alpha|.)  Also returns the number of modes.

    With ``count`` False the number is not needed (None): only the orientations within that distance
    of the desired pose are scanned (:func:`pkm_sim.kinematics.assembly_modes` with ``alpha_range``),
    since a mode farther than the actual pose cannot be the nearest one, and where that scan meets only
    the actual pose's own mode (:func:`~pkm_sim.kinematics.only_assembly_mode_near`) the answer is no
    change without refining it; the full scan runs where the window misses the actual pose's mode."""
    from pkm_sim.robot import ZETA_IDX

    def distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.hypot(*(np.atleast_2d(a)[:, :2] - b[:2]).T) / robot.h + np.abs(wrap_angle(np.atleast_2d(a)[:, 2] - b[2]))

    def modes_in(alpha_range=None) -> np.ndarray | None:
        try:
            return kin.assembly_modes(robot, q[THETA_IDX], q[ZETA_IDX], check_stroke=False, alpha_range=alpha_range)
        except Exception:  # noqa: BLE001 - a diagnostic only: no answer rather than a crash
            return None

    modes = None
    if not count:
        reach = float(distance(pose, pose_desired)[0]) + 4.0 * math.pi / 3600
        a = float(wrap_angle(pose_desired[2]))
        if -math.pi < a - reach and a + reach < math.pi:
            try:
                if kin.only_assembly_mode_near(robot, q[THETA_IDX], q[ZETA_IDX], pose, (a - reach, a + reach)):
                    return False, None  # no other mode within the reach of the actual pose: the same one
            except Exception:  # noqa: BLE001 - a diagnostic only: the scan below answers
                pass
            modes = modes_in((a - reach, a + reach))
            if modes is not None and (modes.shape[0] == 0 or distance(modes, pose).min() > 1e-6):
                modes = None  # the window missed the actual pose's mode: scan them all
    if modes is None:
        modes = modes_in()
    if modes is None:
        return None, None
    if modes.shape[0] == 0:
        return None, 0
    changed = bool(int(np.argmin(distance(modes, pose))) != int(np.argmin(distance(modes, pose_desired))))
    return changed, int(modes.shape[0]) if count else None


# --------------------------------------------------------------------------- files
def _settings(specs: Sequence[RunSpec]) -> dict[str, Any]:
    from pkm_planner.trajectory import paper_path

    s = specs[0]
    p = paper_path()
    start, end = p.poses[0], p.poses[-1]
    return {
        "path": f"straight line in (x, y, alpha) from ({start[0]:.3f} m, {start[1]:.3f} m, "
                f"{math.degrees(start[2]):.0f} deg) to ({end[0]:.3f} m, {end[1]:.3f} m, {math.degrees(end[2]):.0f} deg), "
                f"quintic rest-to-rest in {p.motion_end_time - p.start_time:g} s, then held",
        "path_start": [float(v) for v in start],
        "path_end": [float(v) for v in end],
        "move_time_s": float(p.motion_end_time - p.start_time),
        "duration_s": s.duration,
        "control_period_s": s.control_period,
        "controller": "PID of paper Table 3 per actuator (rotary P 113.4, I 46.7, D 12.3; linear P 3360, I 8774, D 218)",
        "disturbance_wrench": list(s.disturbance_wrench),
        "disturbance_start_s": s.disturbance_start,
        "disturbance_duration_s": s.disturbance_duration,
        "fixed_zeta_m": list(s.fixed_zeta),
        "integrator": s.integrator,
        "id_time_step_s": s.id_time_step,
        "type2_margin": "|det(A)| / (l3^3 h)",
    }


def write_summary(
    entries: Sequence[Mapping[str, Any]],
    specs: Sequence[RunSpec],
    out_dir: str | Path,
    *,
    extra: Mapping[str, Any] | None = None,
) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``summary.md`` into ``out_dir``; returns their paths.

    ``extra`` (e.g. ``{"workspace_map": {...}, "figures": {...}}``) is stored at the top level.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc: dict[str, Any] = {
        "generated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": f"{platform.machine()} {platform.system()} python {platform.python_version()}",
        "settings": _settings(specs),
        "runs": [dict(e) for e in entries],
    }
    if extra:
        doc.update(extra)
    jpath = out / "summary.json"
    jpath.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    mpath = out / "summary.md"
    mpath.write_text(summary_markdown(doc))
    return jpath, mpath


def load_summary(path: str | Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


def _fmt(x: Any, scale: float = 1.0, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    v = float(x) * scale
    if abs(v) < 1e-12:  # round-off of a zero (e.g. the acceleration of a constant profile)
        return "0"
    if abs(v) >= 1000 or abs(v) < 0.01:
        return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}"


#: (header, key, scale) of the markdown table: mm, mrad, N m, N; margins unit-free.
TABLE_COLUMNS: tuple[tuple[str, str, float], ...] = (
    ("configuration", "configuration", 1.0),
    ("planner", "planner", 1.0),
    ("FF", "feedforward", 1.0),
    ("done", "completed", 1.0),
    ("peak pos. err. [mm]", "peak_position_error_m", 1e3),
    ("peak orient. err. [mrad]", "peak_orientation_error_rad", 1e3),
    ("final pos. err. [mm]", "final_position_error_m", 1e3),
    ("final orient. err. [mrad]", "final_orientation_error_rad", 1e3),
    ("peak torque [N m]", "peak_torque_Nm", 1.0),
    ("peak force [N]", "peak_force_N", 1.0),
    ("peak ID torque [N m]", "peak_id_torque_Nm", 1.0),
    ("peak ID force [N]", "peak_id_force_N", 1.0),
    ("min margin", "min_type2_margin", 1.0),
    ("at t [s]", "t_min_type2_margin_s", 1.0),
    ("peak carriage acc. [m/s^2]", "peak_carriage_acceleration_m_s2", 1.0),
)


def summary_table(runs: Iterable[Mapping[str, Any]]) -> str:
    """The markdown table of the runs (units in the headers)."""
    lines = ["| " + " | ".join(h for h, _, _ in TABLE_COLUMNS) + " |",
             "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|"]
    for r in runs:
        cells = []
        for _, key, scale in TABLE_COLUMNS:
            v = r.get(key)
            cells.append(str(v) if isinstance(v, str) else _fmt(v, scale))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_markdown(doc: Mapping[str, Any]) -> str:
    s = doc["settings"]
    dist = s["disturbance_duration_s"]
    when = "over the whole run" if dist is None else f"from {s['disturbance_start_s']} s for {dist} s"
    if dist is None and s["disturbance_start_s"]:
        when = f"from {s['disturbance_start_s']} s to the end"
    parts = [
        "# Experiment summary\n",
        f"Generated {doc['generated']} on {doc['machine']}.\n",
        f"Path: {s['path']}. Simulated {s['duration_s']} s with the PID sampled every "
        f"{s['control_period_s'] * 1e3:g} ms; disturbance wrench [Fx, Fy, Mz] = {s['disturbance_wrench']} "
        f"(N, N, N m) {when}. Fixed planner: zeta = {s['fixed_zeta_m']} m on the active chains. "
        f"Inverse dynamics (ID) along the plan on a {s['id_time_step_s'] * 1e3:g} ms grid, no wrench. "
        f"Margin = {s['type2_margin']} of the actual state.\n",
        summary_table(doc["runs"]),
    ]
    wm = doc.get("workspace_map")
    if wm:
        parts.append("\n## Workspace map\n")
        parts.append(workspace_markdown(wm))
    notes = [(r["run"], n) for r in doc["runs"] for n in r.get("notes", [])]
    errors = [(r["run"], r["error"]) for r in doc["runs"] if r.get("error")]
    if notes or errors:
        parts.append("\n## Notes\n")
        parts += [f"- `{run}`: {msg}\n" for run, msg in errors + notes]
    return "\n".join(parts)


def workspace_markdown(wm: Mapping[str, Any], labels: Mapping[str, str] | None = None) -> str:
    """The workspace map in markdown: per configuration, the fraction of the slice (the poses reachable
    at zeta = 0) whose type-II margin reaches each threshold at zeta = 0 / at the pose's best stroke
    position, the median and 10 % quantile of that margin, and in words what tells them apart."""
    rows = wm.get("configurations") or {}
    if not rows:
        return json.dumps(wm, indent=2) + "\n"
    lab = dict(labels or {})
    name = lambda c: lab.get(c, c)  # noqa: E731
    thr = [str(t) for t in next(iter(rows.values())).get("fraction_by_threshold", {})]
    if not thr:  # a workspace map of one threshold (no fraction per threshold)
        out = [f"Poses of a {wm.get('n_grid')}x{wm.get('n_grid')} grid at alpha = {math.degrees(wm['alpha_rad']):.1f} deg "
               f"reachable at zeta = 0: fraction with a type-II margin >= {wm['threshold']:g}.\n",
               "| configuration | at zeta = 0 | at the best stroke position |", "|---|---|---|"]
        for c, v in rows.items():
            out.append(f"| {name(c)} | {_fmt(v.get('fraction_free_zeta0'))} | {_fmt(v.get('fraction_free_best'))} |")
        return "\n".join(out) + "\n"
    pc = lambda x: f"{100 * x:.0f} %"  # noqa: E731
    out = [f"Poses of a {wm.get('n_grid')}x{wm.get('n_grid')} grid at alpha = {math.degrees(wm['alpha_rad']):.0f} deg that "
           "the robot reaches at zeta = 0: the fraction whose type-II margin |det A| / (l3^3 h) is at least each threshold, "
           "at zeta = 0 / at the pose's best stroke position, and the margin itself (median; the worst 10 % of poses "
           "lie below the 10 % quantile).\n",
           "| configuration | " + " | ".join(f"margin >= {t}" for t in thr) + " | median margin | 10 % quantile |",
           "|---|" + "---|" * (len(thr) + 2)]
    for c, v in rows.items():
        f, q = v["fraction_by_threshold"], v.get("margin_quantiles", {})
        cells = [f"{pc(f[t][0])} / {pc(f[t][1])}" for t in thr]
        cells += [f"{q[k][0]:.2f} / {q[k][1]:.2f}" if k in q else "–" for k in ("0.5", "0.1")]
        out.append(f"| {name(c)} | " + " | ".join(cells) + " |")
    out.append("")
    out.append(_workspace_words(rows, thr, name))
    return "\n".join(out) + "\n"


def _workspace_words(rows: Mapping[str, Any], thr: Sequence[str], name) -> str:
    """What the workspace map shows, from its numbers: at the lowest threshold the configurations
    hardly differ; the threshold where their best-stroke fractions spread most tells them apart."""
    lo = thr[0]
    f_lo = [v["fraction_by_threshold"][lo][1] for v in rows.values()]
    spread = {t: max(v["fraction_by_threshold"][t][1] for v in rows.values())
              - min(v["fraction_by_threshold"][t][1] for v in rows.values()) for t in thr}
    t_best = max(thr, key=lambda t: spread[t])
    by = sorted(rows, key=lambda c: rows[c]["fraction_by_threshold"][t_best][1])
    lo_c, hi_c = by[0], by[-1]
    med = {c: rows[c].get("margin_quantiles", {}).get("0.5", [math.nan, math.nan]) for c in rows}
    q10 = {c: rows[c].get("margin_quantiles", {}).get("0.1", [math.nan, math.nan]) for c in rows}
    pc = lambda x: f"{100 * x:.0f} %"  # noqa: E731
    return (f"At a margin of {lo} the configurations hardly differ ({pc(min(f_lo))} to {pc(max(f_lo))} of the slice at "
            "the best stroke position: the type-II locus is a thin curve, and almost every pose clears it by a little). "
            f"What the stroke buys is margin: at {t_best} (where they differ most) {name(lo_c)} keeps "
            f"{pc(rows[lo_c]['fraction_by_threshold'][t_best][1])} of the slice and {name(hi_c)} "
            f"{pc(rows[hi_c]['fraction_by_threshold'][t_best][1])} at the best stroke position; the median margin goes "
            f"from {med[lo_c][1]:.2f} to {med[hi_c][1]:.2f}, and the worst 10 % of the poses from below "
            f"{q10[lo_c][1]:.2f} to below {q10[hi_c][1]:.2f}.")
