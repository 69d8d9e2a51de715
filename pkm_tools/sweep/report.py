"""``pkm sweep report DIR``: figures, a summary and (optionally) the README section of a study.

Writes into DIR: ``summary.json`` and ``summary.md`` (per configuration and planner: runs,
completed, fraction whose plan / actual motion crosses a type-II singularity, medians), the
paired comparison (same sample, planner A vs planner B), ``fig_cdf.png`` (CDFs of peak
orientation error, minimum margin and peak carriage force), ``fig_crossings.png`` and
``fig_paired.png``.  With ``readme``, the section between ``<!-- sweep:start -->`` and
``<!-- sweep:end -->`` ("Beyond the paper: random moves") is regenerated from those numbers;
a study on the paper's path (``move: {type: paper}``, e.g. model_errors.yaml) adds its
robustness table: each redundant configuration's peak errors over the 3RRR's on the same draw.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .store import Store, read_table

__all__ = ["summarise", "robustness", "make_report", "readme_section", "START", "END"]

START = "<!-- sweep:start -->"
END = "<!-- sweep:end -->"
_CDF = (("peak_orientation_error_rad", "peak orientation error [mrad]", 1e3, True),
        ("min_type2_margin", "minimum type-II margin of the motion", 1.0, True),
        ("peak_force_N", "peak carriage force [N]", 1.0, True))


def _groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    out: dict[tuple[str, str], list] = {}
    for r in rows:
        out.setdefault((r["configuration"], r["planner"]), []).append(r)
    return out


def _median(vals: Sequence[Any]) -> float | None:
    v = [float(x) for x in vals if x is not None]
    return float(np.median(v)) if v else None


def _fraction(flags: Sequence[Any]) -> float | None:
    """Fraction of true flags among the known ones (a run that could not start has none)."""
    v = [bool(x) for x in flags if x is not None]
    return sum(v) / len(v) if v else None


def summarise(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per (configuration, planner) statistics and the paired planner comparisons."""
    groups = []
    for (cfg, pl), rs in _groups(rows).items():
        n = len(rs)
        groups.append({
            "configuration": cfg, "planner": pl, "runs": n,
            "completed": sum(bool(r["completed"]) for r in rs) / n,
            # of the runs that started: one whose plan cannot start (a fixed planner's sliders out of
            # reach of a move) has no crossing to count, and counts under "completed"
            "crossed_plan": _fraction([r["crossed_plan"] for r in rs]),
            "crossed_actual": _fraction([r["crossed_actual"] for r in rs]),
            "median_min_margin": _median([r["min_type2_margin"] for r in rs]),
            "median_peak_orientation_error_rad": _median([r["peak_orientation_error_rad"] for r in rs]),
            "median_peak_force_N": _median([r["peak_force_N"] for r in rs]),
            "median_peak_carriage_acceleration_m_s2": _median([r["peak_carriage_acceleration_m_s2"] for r in rs]),
        })
    # paired: the same sample (the same move and model) with two planners on one configuration
    paired = []
    by = {(r["sample"], r["configuration"], r["planner"], r["feedforward"], r["pid_scale"], r["mz_Nm"]): r for r in rows}
    cfgs = sorted({r["configuration"] for r in rows if r["planner"] != "none"})
    planners = [p for p in ("fixed", "gradient", "optimized") if any(r["planner"] == p for r in rows)]
    for cfg in cfgs:
        for i, a in enumerate(planners):
            for b in planners[i + 1:]:
                pairs = [(by[k], by[(k[0], cfg, b, *k[3:])]) for k in by
                         if k[1] == cfg and k[2] == a and (k[0], cfg, b, *k[3:]) in by]
                pairs = [(x, y) for x, y in pairs if x["min_type2_margin"] is not None and y["min_type2_margin"] is not None]
                if not pairs:
                    continue
                ratio = [y["min_type2_margin"] / x["min_type2_margin"] for x, y in pairs if x["min_type2_margin"] > 0]
                paired.append({
                    "configuration": cfg, "a": a, "b": b, "pairs": len(pairs),
                    "b_larger_margin": sum(y["min_type2_margin"] > x["min_type2_margin"] for x, y in pairs) / len(pairs),
                    "median_margin_ratio_b_over_a": _median(ratio),
                    "b_crosses_where_a_does_not": sum(y["crossed_actual"] and not x["crossed_actual"] for x, y in pairs),
                    "a_crosses_where_b_does_not": sum(x["crossed_actual"] and not y["crossed_actual"] for x, y in pairs),
                })
    return {"runs": len(rows), "samples": len({r["sample"] for r in rows}), "groups": groups, "paired": paired,
            "paper_path": bool(rows) and all(r["x0_m"] is None for r in rows),
            "mz_values": sorted({float(r["mz_Nm"]) for r in rows}), "robustness": robustness(rows)}


#: What a redundant run is compared with: the 3RRR's run of the same draw (model, move) and settings.
def _setting(r: Mapping[str, Any]) -> tuple:
    return (r["sample"], r["feedforward"], r["pid_scale"], r["fx_N"], r["fy_N"], r["mz_Nm"])


def robustness(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per redundant (configuration, planner): its advantage over the 3RRR on the same draw (the
    same simulated model errors, move and disturbance): the ratio of the peak orientation errors
    (redundant / 3RRR; < 1 is an advantage), how often it holds, its median and worst value, and
    the same for the peak position error; per disturbance torque Mz as well."""
    base = {_setting(r): r for r in rows if r["configuration"] == "3rrr" and r["completed"]}
    out = []
    for (cfg, pl), rs in _groups(rows).items():
        if cfg == "3rrr":
            continue
        pairs = [(base[_setting(r)], r) for r in rs if _setting(r) in base]
        ok = [(b, r) for b, r in pairs if r["completed"] and b["peak_orientation_error_rad"]
              and r["peak_orientation_error_rad"] is not None and b["peak_position_error_m"]
              and r["peak_position_error_m"] is not None]
        if not ok:
            continue
        ra = [r["peak_orientation_error_rad"] / b["peak_orientation_error_rad"] for b, r in ok]
        rp = [r["peak_position_error_m"] / b["peak_position_error_m"] for b, r in ok]
        by_mz = {}
        for (_b, r), x in zip(ok, ra):
            by_mz.setdefault(float(r["mz_Nm"]), []).append(x)
        out.append({
            "configuration": cfg, "planner": pl, "pairs": len(pairs), "compared": len(ok),
            "not_completed": sum(not r["completed"] for _, r in pairs),
            "advantage_orientation": sum(x < 1.0 for x in ra) / len(ra),
            "median_ratio_orientation": _median(ra), "worst_ratio_orientation": float(max(ra)),
            "advantage_position": sum(x < 1.0 for x in rp) / len(rp),
            "median_ratio_position": _median(rp), "worst_ratio_position": float(max(rp)),
            "crossed_actual": sum(bool(r["crossed_actual"]) for _, r in pairs) / len(pairs),
            "median_ratio_orientation_by_mz": {f"{k:g}": _median(v) for k, v in sorted(by_mz.items())},
        })
    return out


def _figures(rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any], out: Path) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}
    groups = _groups(rows)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (key, label, scale, logx) in zip(axes, _CDF):
        for (cfg, pl), rs in groups.items():
            v = np.sort([float(r[key]) * scale for r in rs if r[key] is not None])
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", label=f"{cfg} / {pl}")
        if logx:
            ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs <= x")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig_cdf.png", dpi=110)
    plt.close(fig)
    figs["cdf"] = "fig_cdf.png"

    g = summary["groups"]
    fig, ax = plt.subplots(figsize=(10, 4))
    x = np.arange(len(g))
    ax.bar(x - 0.2, [e["crossed_plan"] or 0.0 for e in g], 0.4, label="plan crosses type II")
    ax.bar(x + 0.2, [e["crossed_actual"] or 0.0 for e in g], 0.4, label="actual motion crosses type II")
    ax.set_xticks(x, [f"{e['configuration']}\n{e['planner']}" for e in g], fontsize=8)
    ax.set_ylabel("fraction of moves")
    ax.set_ylim(0, 1)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig_crossings.png", dpi=110)
    plt.close(fig)
    figs["crossings"] = "fig_crossings.png"

    cfgs = sorted({r["configuration"] for r in rows if r["planner"] != "none"})
    if cfgs:
        fig, axes = plt.subplots(1, len(cfgs), figsize=(4.2 * len(cfgs), 4), squeeze=False)
        by = {(r["sample"], r["configuration"], r["planner"], r["mz_Nm"], r["pid_scale"]): r for r in rows}
        for ax, cfg in zip(axes[0], cfgs):
            for pl in ("gradient", "optimized"):
                pts = [(by[k]["min_type2_margin"], by[(k[0], cfg, pl, *k[3:])]["min_type2_margin"]) for k in by
                       if k[1] == cfg and k[2] == "fixed" and (k[0], cfg, pl, *k[3:]) in by]
                pts = [(a, b) for a, b in pts if a is not None and b is not None and a > 0 and b > 0]
                if pts:
                    a, b = np.array(pts).T
                    ax.loglog(a, b, "o", ms=4, label=f"{pl} vs fixed")
            lim = ax.get_xlim()
            ax.plot(lim, lim, "k:", lw=1)
            ax.set_title(cfg)
            ax.set_xlabel("min margin, fixed")
            ax.set_ylabel("min margin, other planner (same move)")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "fig_paired.png", dpi=110)
        plt.close(fig)
        figs["paired"] = "fig_paired.png"
    return figs


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100.0 * x:.0f} %"


def _g(x: float | None, scale: float = 1.0) -> str:
    return "–" if x is None else f"{x * scale:.3g}"


def readme_section(summary: Mapping[str, Any], rel: str) -> str:
    """The README section of one study, every number from ``summary``: random moves, or (a study
    on the paper's path) the robustness of each configuration's advantage to model errors."""
    if summary.get("paper_path"):
        return robustness_section(summary, rel)
    m = summary["manifest"]
    lines = [
        "## Beyond the paper: random moves (generated by `make study`)", "",
        f"Study `{m['study']}` ({m['study_file']}): {summary['runs']} closed-loop runs" + _limit_note(m)
        + f", {summary['samples']} random "
        f"rest-to-rest move{'s' if summary['samples'] != 1 else ''} between poses sampled in the reachable, working-mode "
        "workspace, each run by every "
        "configuration and planner (the paper's PID and disturbance). Rebuilt by `make study` "
        f"(`pkm sweep` on Dask, then `pkm sweep report`); the table is in `{rel}/runs/`.", "",
        "| configuration | planner | runs | completed | plan crosses type II (of the runs that started) | "
        "motion crosses type II (of the runs that started) | "
        "median min margin | median peak orient. err. [mrad] | median peak carriage force [N] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for e in summary["groups"]:
        lines.append(f"| {e['configuration']} | {e['planner']} | {e['runs']} | {_pct(e['completed'])} | "
                     f"{_pct(e['crossed_plan'])} | {_pct(e['crossed_actual'])} | {_g(e['median_min_margin'])} | "
                     f"{_g(e['median_peak_orientation_error_rad'], 1e3)} | {_g(e['median_peak_force_N'])} |")
    if summary["paired"]:
        lines += ["", "Paired comparison (the same moves): how often planner B keeps a larger minimum margin "
                  "than planner A, and the median ratio of the two.", "",
                  "| configuration | A | B | pairs | B larger | median margin B / A | only B crosses | only A crosses |",
                  "|---|---|---|---|---|---|---|---|"]
        for p in summary["paired"]:
            lines.append(f"| {p['configuration']} | {p['a']} | {p['b']} | {p['pairs']} | {_pct(p['b_larger_margin'])} | "
                         f"{_g(p['median_margin_ratio_b_over_a'])} | {p['b_crosses_where_a_does_not']} | "
                         f"{p['a_crosses_where_b_does_not']} |")
    lines += ["", "What it shows:", ""] + [f"- {s}" for s in _findings(summary)]
    for key, alt in (("cdf", "CDFs of peak orientation error, minimum margin and peak carriage force"),
                     ("crossings", "Fraction of moves whose plan and whose motion cross a type-II singularity"),
                     ("paired", "Minimum margin on the same move: gradient and optimized vs fixed")):
        if key in summary.get("figures", {}):
            lines += ["", f"![{alt}.]({rel}/{summary['figures'][key]})"]
    return "\n".join(lines) + "\n"


def _limit_note(m: Mapping[str, Any]) -> str:
    """Which part of the study the results are: --limit, or the finished tasks of an interrupted sweep."""
    out = f" (the first {m['n_runs']} of its {m['n_runs_study']}: --limit)" if m["n_runs"] < m["n_runs_study"] else ""
    if m.get("tasks_finished", m["n_tasks"]) < m["n_tasks"]:
        out += (f" (an unfinished sweep: {m['tasks_finished']} of its {m['n_tasks']} tasks; `pkm sweep ... --resume` "
                "finishes it)")
    return out


def robustness_section(summary: Mapping[str, Any], rel: str) -> str:
    """How robust each configuration's advantage over the 3RRR is (a paper-path study)."""
    m = summary["manifest"]
    g = {(e["configuration"], e["planner"]): e for e in summary["groups"]}
    mz = ", ".join(f"{v:g}" for v in summary["mz_values"])
    lines = [
        "### How robust is each configuration's advantage? Model errors on the paper's path", "",
        f"Study `{m['study']}` ({m['study_file']}): {summary['runs']} closed-loop runs{_limit_note(m)} on the paper's path, "
        f"{summary['samples']} draw{'s' if summary['samples'] != 1 else ''} of the simulated robot's masses, inertia and "
        "link lengths (planner and controller "
        f"keep the nominal model) x the disturbance torque Mz in {{{mz}}} N m, every configuration and planner on the "
        "same draws. The advantage of a redundant configuration is the ratio of its peak orientation (position) error "
        f"to the 3RRR's on the same draw and Mz (< 1: smaller error); the table is in `{rel}/runs/`.", "",
        "| configuration | planner | draws | advantage holds (orient.) | median ratio orient. | worst ratio orient. | "
        "advantage holds (position) | median ratio pos. | worst ratio pos. | motion crosses type II |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    base = g.get(("3rrr", "none"))
    if base:
        lines.append(f"| 3rrr | none | {base['runs']} | (reference) | 1 | 1 | (reference) | 1 | 1 | "
                     f"{_pct(base['crossed_actual'])} |")
    for e in summary["robustness"]:
        lines.append(f"| {e['configuration']} | {e['planner']} | {e['compared']} | {_pct(e['advantage_orientation'])} | "
                     f"{_g(e['median_ratio_orientation'])} | {_g(e['worst_ratio_orientation'])} | "
                     f"{_pct(e['advantage_position'])} | {_g(e['median_ratio_position'])} | "
                     f"{_g(e['worst_ratio_position'])} | {_pct(e['crossed_actual'])} |")
    lines += ["", "What it shows:", ""] + [f"- {s}" for s in _robust_findings(summary)]
    if "cdf" in summary.get("figures", {}):
        lines += ["", f"![CDFs of peak orientation error, minimum margin and peak carriage force under model errors.]"
                      f"({rel}/{summary['figures']['cdf']})"]
    return "\n".join(lines) + "\n"


def _robust_findings(summary: Mapping[str, Any]) -> list[str]:
    out = []
    rb = summary["robustness"]
    if not rb:
        return ["No redundant run could be compared with a 3RRR run of the same draw."]
    held = [e for e in rb if e["advantage_orientation"] == 1.0]
    if held:
        out.append("The advantage in orientation error holds on every draw for "
                   + ", ".join(f"{e['configuration']} / {e['planner']} (worst ratio {_g(e['worst_ratio_orientation'])})"
                               for e in held) + ".")
    lost = [e for e in rb if e["advantage_orientation"] < 1.0]
    for e in lost:
        out.append(f"{e['configuration']} / {e['planner']} loses it on {_pct(1.0 - e['advantage_orientation'])} of the "
                   f"draws (worst ratio {_g(e['worst_ratio_orientation'])}).")
    best = min(rb, key=lambda e: e["median_ratio_orientation"])
    worst = max(rb, key=lambda e: e["median_ratio_orientation"])
    out.append(f"Median orientation-error ratio: from {_g(best['median_ratio_orientation'])} "
               f"({best['configuration']} / {best['planner']}) to {_g(worst['median_ratio_orientation'])} "
               f"({worst['configuration']} / {worst['planner']}).")
    if len(summary["mz_values"]) > 1:
        e = best
        out.append(f"{e['configuration']} / {e['planner']} by Mz: "
                   + ", ".join(f"{k} N m: {_g(v)}" for k, v in e["median_ratio_orientation_by_mz"].items())
                   + " (median ratio).")
    nc = [e for e in rb if e["not_completed"]]
    for e in nc:
        out.append(f"{e['configuration']} / {e['planner']}: {e['not_completed']} run(s) did not complete.")
    return out


def _findings(summary: Mapping[str, Any]) -> list[str]:
    g = {(e["configuration"], e["planner"]): e for e in summary["groups"]}
    out = []
    base = g.get(("3rrr", "none"))
    if base:
        out.append(f"The 3RRR's plan crosses a type-II singularity on {_pct(base['crossed_plan'])} of the moves and its "
                   f"motion on {_pct(base['crossed_actual'])}.")
    red = [e for e in summary["groups"] if e["planner"] != "none"]
    if red:
        def rank(e: Mapping[str, Any]) -> tuple[float, float]:
            return (1.0 if e["crossed_actual"] is None else e["crossed_actual"], -(e["median_min_margin"] or 0.0))
        best, worst = min(red, key=rank), max(red, key=rank)
        out.append(f"Among the redundant robots, {best['configuration']} with the {best['planner']} planner crosses least "
                   f"({_pct(best['crossed_actual'])} of the motions, median minimum margin {_g(best['median_min_margin'])}); "
                   f"{worst['configuration']} with {worst['planner']} most ({_pct(worst['crossed_actual'])}, "
                   f"{_g(worst['median_min_margin'])}).")
    for p in summary["paired"]:
        if p["a"] == "fixed":
            out.append(f"{p['configuration']}: {p['b']} keeps a larger minimum margin than fixed sliders on "
                       f"{_pct(p['b_larger_margin'])} of {p['pairs']} moves "
                       f"(median ratio {_g(p['median_margin_ratio_b_over_a'])}).")
    return out


def _study_summary(out: Path) -> dict[str, Any]:
    """Summary files and figures of the study in ``out`` (written there); returns the summary."""
    store = Store(out)
    if not store.exists():
        from pkm_sim.errors import ConfigError

        raise ConfigError(f"pkm sweep report {out}: no manifest.json there; valid: an output folder of pkm sweep")
    rows = read_table(out).to_pylist()
    summary = summarise(rows)
    m = store.manifest()
    summary["manifest"] = {k: m[k] for k in ("study", "study_file", "n_runs", "n_runs_study", "chunk", "n_tasks")}
    summary["manifest"]["tasks_finished"] = len(store.finished(m))
    summary["figures"] = _figures(rows, summary, out) if rows else {}
    (out / "summary.json").write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n")
    (out / "summary.md").write_text(readme_section(summary, "."))
    return summary


def make_report(out: Path | Sequence[Path], readme: str | Path | None = None) -> dict[str, Any]:
    """Summary files and figures of the study (or studies) in ``out``; with ``readme``, its section
    between :data:`START` and :data:`END` is regenerated from them (the studies in the given
    order).  Returns the summary of the first study (``"studies"``: all of them)."""
    outs = [Path(out)] if isinstance(out, (str, Path)) else [Path(o) for o in out]
    summaries = [_study_summary(o) for o in outs]
    if readme:
        rp = Path(readme)
        parts = []
        for o, sm in zip(outs, summaries):
            rel = os.path.relpath(o.resolve(), rp.parent.resolve()).replace(os.sep, "/")
            parts.append(readme_section(sm, rel))
        if not summaries[0].get("paper_path"):
            body = "\n".join(parts)
        else:  # no random-moves study: the heading of the section still names it
            body = "## Beyond the paper (generated by `make study`)\n\n" + "\n".join(parts)
        text = rp.read_text() if rp.exists() else ""
        block = f"{START}\n{body}\n{END}"
        if START in text and END in text and text.index(START) < text.index(END):
            text = text[:text.index(START)] + block + text[text.index(END) + len(END):]
        else:
            text = text.rstrip("\n") + "\n\n" + block + "\n"
        rp.write_text(text)
    return {**summaries[0], "studies": summaries}
