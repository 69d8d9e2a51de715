"""The "Results" section of docs/results.md and its headline block in README.md, both built
from ``summary.json``.

The section is the block ``results`` (between ``<!-- results:start -->`` and
``<!-- results:end -->``), the headline the block ``results-headline``; every number in them is
read from the summary (the text only says how to read them).  A file without the markers gets
the block appended.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..doc_blocks import link, markers, write_block
from .summary import load_summary, summary_table, workspace_markdown

__all__ = ["START", "END", "results_section", "results_headline", "write_results"]

START, END = markers("results")

_LABEL = {"3rrr": "3RRR", "prrr_2rrr": "PRRR+2RRR", "2prrr_rrr": "2PRRR+RRR", "3prrr": "3PRRR"}


def _find(runs: Sequence[Mapping[str, Any]], cfg: str, planner: str, ff: bool = False) -> Mapping[str, Any] | None:
    for r in runs:
        if r["configuration"] == cfg and r["planner"] == planner and bool(r["feedforward"]) == ff:
            return r
    return None


def _g(x: Any, digits: int = 3) -> str:
    if x is None:
        return "n/a"
    v = float(x)
    return "0" if abs(v) < 1e-9 else f"{v:.{digits}g}"


def _mm(x: Any) -> str:
    return "n/a" if x is None else f"{1e3 * float(x):.3g} mm"


def _mrad(x: Any) -> str:
    return "n/a" if x is None else f"{1e3 * float(x):.3g} mrad ({math.degrees(float(x)):.2g} deg)"


def _pose(p: Sequence[float]) -> str:
    return f"({p[0]:.3f} m, {p[1]:.3f} m, {math.degrees(p[2]):.0f} deg)"


def _figure_links(figures: Mapping[str, str], rel: str) -> list[str]:
    captions = {
        "workspace": "Workspace slice at the orientation of the path where the 3RRR meets det(A) = 0: start and "
                     "end poses, the path, the type-II locus at zeta = 0 (dashed) and at each planner's zeta (solid).",
        "tracking": "Desired and actual x, y, alpha, and the errors (cf. the paper's Fig. 4-5).",
        "efforts": "Applied torques and forces, and the inverse dynamics along the plan (cf. Fig. 6-7).",
        "margin": "Type-II margin |det A|/(l3^3 h) of the actual state over time, every configuration.",
        "zeta": "Slider positions zeta(t), planned and actual, for each planner.",
        "planners": "The planners compared per configuration (no feed-forward).",
        "workspace_map": "Type-II-free part of a workspace slice at zeta = 0 and at the best stroke position.",
        "animation": "The 3RRR beside the 3PRRR (gradient flow), platform coloured by the margin.",
    }
    out = []
    for key, cap in captions.items():
        if key in figures:
            link = f"{rel}/{figures[key]}" if rel else figures[key]
            out.append(f"![{cap}]({link})\n\n*{cap}*\n")
    return out


def _best(rows: Sequence[Mapping[str, Any]], key: str) -> Mapping[str, Any] | None:
    rows = [r for r in rows if r.get(key) is not None]
    return max(rows, key=lambda r: r[key]) if rows else None


def _findings(runs: Sequence[Mapping[str, Any]], r0: Mapping[str, Any] | None) -> list[str]:
    """Comparisons computed from the summary (planners, configurations, stiffness at the end)."""
    out = []
    noff = [r for r in runs if not r["feedforward"]]
    crossed = [r["run"] for r in noff + [r for r in runs if r["feedforward"]]
               if r["configuration"] != "3rrr" and r.get("t_type2_crossing_s") is not None]
    red = [r for r in runs if r["configuration"] != "3rrr"]
    if red:
        out.append("- Type-II crossings of the actual state in the redundant runs: "
                   + (", ".join(f"`{c}`" for c in crossed) if crossed else "none") + "; smallest margin among them "
                   f"{_g(min(r['min_type2_margin'] for r in red))}"
                   + (f" (3RRR: {_g(r0['min_type2_margin'])})." if r0 else "."))
    for cfg in ("3prrr", "2prrr_rrr", "prrr_2rrr"):
        f, g, o = (_find(runs, cfg, p) for p in ("fixed", "gradient", "optimized"))
        if f and g:
            txt = (f"- {_LABEL[cfg]}, planning strategy: the gradient flow changes the minimum margin from "
                   f"{_g(f['min_type2_margin'])} (fixed zeta) to {_g(g['min_type2_margin'])} and the peak carriage force "
                   f"from {_g(f['peak_force_N'])} N to {_g(g['peak_force_N'])} N (carriage acceleration up to "
                   f"{_g(g.get('peak_carriage_acceleration_m_s2'))} m/s^2)")
            if o:
                txt += (f"; the offline-optimised profile reaches {_g(o['min_type2_margin'])} with "
                        f"{_g(o['peak_force_N'])} N (up to {_g(o.get('peak_carriage_acceleration_m_s2'))} m/s^2)")
            out.append(txt + ".")
    best = {cfg: _best([r for r in noff if r["configuration"] == cfg], "min_type2_margin")
            for cfg in ("3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr")}
    if sum(v is not None for v in best.values()) > 1:
        out.append("- Best minimum margin per configuration (no FF): " + "; ".join(
            f"{_LABEL[c]} {_g(b['min_type2_margin'])} ({b['planner']})" for c, b in best.items() if b) + ".")
    amp = []
    for cfg, b in best.items():
        if b and b.get("final_actuator_error_rad") and b.get("final_orientation_error_rad") is not None \
                and not b.get("assembly_mode_changed"):
            amp.append(f"{_LABEL[cfg]} ({b['planner']}): {_mrad(b['final_orientation_error_rad'])} of orientation "
                       f"error for {_mrad(b['final_actuator_error_rad'])} of actuator error, final margin "
                       f"{_g(b.get('final_type2_margin'))}")
    if amp:
        out.append("- At the end of the hold the integral action has not yet removed the actuator errors caused by "
                   "the constant disturbance; how much of that reaches the platform depends on the margin: "
                   + "; ".join(amp) + ".")
    return out


def results_section(doc: Mapping[str, Any], results_rel: str = "results") -> str:
    """The markdown of the results section (without the markers)."""
    runs = doc["runs"]
    s = doc["settings"]
    fig = doc.get("figures", {})
    dist = s["disturbance_duration_s"]
    when = "over the whole run" if dist is None else f"from t = {s['disturbance_start_s']} s for {dist} s"
    mode = "ROS 2 node set in lockstep, one bag per run" if any(r.get("bag") for r in runs) else "ROS-free core (--no-ros)"
    lines = [
        "## Results\n",
        f"*Regenerated by `make demo` ({doc.get('command', 'python -m pkm_tools.experiment')}) on "
        f"{doc['generated']}, {doc['machine']}; numbers from [`{results_rel}/summary.json`]({results_rel}/summary.json), "
        f"table also in [`{results_rel}/summary.md`]({results_rel}/summary.md). "
        f"Mode: {mode}; "
        f"wall time {doc.get('wall_time_s', 0.0):.0f} s.*\n",
        "### The experiment\n",
        f"The end effector follows a pick-and-place path (the paper's Fig. 3 gives no numbers; this one reproduces "
        f"its Fig. 3-7): a straight line in (x, y, alpha) from {_pose(s['path_start'])} to {_pose(s['path_end'])}, "
        f"rest to rest with a quintic time law in {s['move_time_s']:g} s, then held until {s['duration_s']:g} s. "
        f"Every actuator has its own PID with the gains of the paper's Table 3, sampled every "
        f"{1e3 * s['control_period_s']:g} ms; a disturbance wrench [Fx, Fy, Mz] = {s['disturbance_wrench']} (N, N, N m) "
        f"acts on the platform {when}. Each redundant configuration runs with a fixed slider position "
        f"zeta = {s['fixed_zeta_m']} m (active chains; locked chains stay at 0), with the gradient flow of the paper's "
        f"eq. 22, and with the offline-optimised profile when available; every run is repeated with the "
        f"inverse-dynamics feed-forward (FF) of the planned motion added to the PID. "
        f"The type-II margin is {s['type2_margin']} (unit-free; 0 at a type-II singularity, where the platform "
        f"gains a degree of freedom the actuators cannot control). Inverse dynamics (ID) is computed along the plan on a "
        f"{1e3 * s['id_time_step_s']:g} ms grid without the disturbance.\n",
    ]
    r0 = _find(runs, "3rrr", "none")
    if r0:
        lines.append("### Why the 3RRR fails here\n")
        txt = (f"With its sliders fixed at zeta = 0 the 3RRR's actuator positions are set by the pose (in a given "
               f"working mode), and along this path det(A) of the planned motion changes sign at "
               f"t = {_g(r0.get('t_type2_crossing_plan_s'))} s: "
               f"the path crosses a type-II singularity. The inverse dynamics needed to follow the plan peaks at "
               f"{_g(r0['peak_id_torque_Nm'])} N m (t = {_g(r0.get('t_peak_id_torque_s'))} s) on the "
               f"{1e3 * r0['id_time_step_s']:g} ms grid; it diverges like 1/|t - t_c| there, so a finer grid gives a "
               f"larger number. In closed loop the actuators only see their own errors: the actual state reaches a "
               f"margin of {_g(r0['min_type2_margin'])} (first sign change of det(A) at t = "
               f"{_g(r0.get('t_type2_crossing_s'))} s); there the actuators cannot hold the platform, which turns "
               f"under the disturbance torque, and the "
               f"peak errors are {_mm(r0['peak_position_error_m'])} and {_mrad(r0['peak_orientation_error_rad'])}; at "
               f"the end they are still {_mm(r0['final_position_error_m'])} and "
               f"{_mrad(r0['final_orientation_error_rad'])}")
        if r0.get("assembly_mode_changed"):
            txt += (f", because the platform has passed into another assembly mode of the same actuator positions "
                    f"(the actuators are within {_mrad(r0.get('final_actuator_error_rad'))} of their setpoints)")
        lines.append(txt + ".\n")
    lines.append("### What the planners do\n")
    gp = next((r.get("planner_params") for r in runs if r["planner"] == "gradient" and r.get("planner_params")), None)
    ptxt = ("A redundant robot can place its active sliders anywhere on their stroke for the same platform pose, "
            "which moves the type-II locus (see the workspace figure). *fixed* keeps them where they start. "
            "*gradient* integrates the paper's eq. 22, zeta'' = grad phi(zeta) + Gamma(zeta, zeta'), online: phi is the "
            "type-II margin, with a term that keeps each leg away from its reach limit, and Gamma adds damping and "
            "springs/dampers at the ends of the stroke.")
    if gp:
        keys = [k for k in ("gain", "damping", "max_acceleration", "measure", "margin_target", "leg_reach_threshold") if k in gp]
        ptxt += " Its parameters here: " + ", ".join(f"{k} = {gp[k]}" for k in keys) + "."
    if any(r["planner"] == "optimized" for r in runs):
        ptxt += (" *optimized* chooses the whole zeta(t) profile offline, before the move, to maximise the minimum "
                 "margin along the path while limiting the carriage accelerations.")
    lines.append(ptxt + "\n")
    # comparisons, per configuration
    comp = []
    for cfg in ("3prrr", "2prrr_rrr", "prrr_2rrr"):
        rows = [r for r in runs if r["configuration"] == cfg and not r["feedforward"]]
        if not rows:
            continue
        parts = []
        for r in rows:
            parts.append(
                f"{r['planner']}: min margin {_g(r['min_type2_margin'])}, peak orientation error "
                f"{_mrad(r['peak_orientation_error_rad'])}, final {_mrad(r['final_orientation_error_rad'])}, "
                f"peak applied {_g(r['peak_torque_Nm'])} N m / {_g(r['peak_force_N'])} N, peak ID "
                f"{_g(r['peak_id_torque_Nm'])} N m / {_g(r.get('peak_id_force_N'))} N, peak carriage acceleration "
                f"{_g(r.get('peak_carriage_acceleration_m_s2'))} m/s^2"
                + ("" if r["completed"] else f" (**stopped**: {r.get('error', '')[:120]})"))
        comp.append(f"- **{_LABEL[cfg]}** — " + "; ".join(parts) + ".")
    comp += _findings(runs, r0)
    if comp:
        lines.append("### How much redundancy helps, per configuration and planner (no FF)\n")
        if r0:
            comp.insert(0, f"- **3RRR** — min margin {_g(r0['min_type2_margin'])}, peak orientation error "
                           f"{_mrad(r0['peak_orientation_error_rad'])}, final {_mrad(r0['final_orientation_error_rad'])}, "
                           f"peak ID torque {_g(r0['peak_id_torque_Nm'])} N m.")
        lines.append("\n".join(comp) + "\n")
    wm = doc.get("workspace_map")
    if wm and wm.get("configurations"):
        lines.append("### Workspace map\n")
        lines.append(workspace_markdown(wm, _LABEL))
    lines.append("### Summary table\n")
    lines.append("Errors are actual minus the path; efforts are the applied (saturated) ones; margins are of the "
                 "actual state. mm and mrad for readability; SI in the JSON.\n")
    lines.append(summary_table(runs))
    lines.append("### Figures\n")
    lines += _figure_links(fig, results_rel)
    return "\n".join(lines)


def results_headline(doc: Mapping[str, Any], doc_link: str) -> str:
    """The README's lines on the results: the 3RRR on the paper's path beside the best
    redundant run of each configuration (by minimum margin, no FF), with a link to the section."""
    runs = [r for r in doc["runs"] if not r["feedforward"]]
    r0 = _find(runs, "3rrr", "none")
    parts = []
    if r0:
        parts.append(f"the 3RRR reaches a type-II margin of {_g(r0['min_type2_margin'])} and a peak orientation error "
                     f"of {_mrad(r0['peak_orientation_error_rad'])}")
    for cfg in ("3prrr", "2prrr_rrr", "prrr_2rrr"):
        b = _best([r for r in runs if r["configuration"] == cfg], "min_type2_margin")
        if b:
            parts.append(f"the {_LABEL[cfg]} ({b['planner']}) {_g(b['min_type2_margin'])} and "
                         f"{_mrad(b['peak_orientation_error_rad'])}")
    where = "through the node set" if any(r.get("bag") for r in doc["runs"]) else "on the ROS-free core"
    return (f"On the paper's pick-and-place path, {len(doc['runs'])} runs {where} "
            f"([{doc_link}]({doc_link}), `make demo`): " + "; ".join(parts) + ".")


def write_results(summary_path: str | Path, doc_path: str | Path, headline_path: str | Path | None = None) -> Path:
    """Replace the results section of ``doc_path`` with one built from ``summary_path``, and the
    headline block of ``headline_path`` (README.md) where one is given."""
    summary_path, doc_path = Path(summary_path), Path(doc_path)
    doc = load_summary(summary_path)
    write_block(doc_path, "results", results_section(doc, link(summary_path.parent, doc_path)))
    if headline_path is not None:
        write_block(headline_path, "results-headline", results_headline(doc, link(doc_path, headline_path)))
    return doc_path
