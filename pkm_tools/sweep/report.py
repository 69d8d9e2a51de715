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


#: Bootstrap resamples of the confidence intervals, and their level.
BOOTSTRAP_RESAMPLES = 1000
CI_LEVEL = 0.95
#: The planners a move's runs are compared between (A, B), in this order, on each redundant configuration.
PAIRS = (("none", "fixed"), ("none", "gradient"), ("none", "optimized"), ("fixed", "gradient"), ("fixed", "optimized"),
         ("gradient", "optimized"))


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
    """The column ``key`` as floats, NaN where it is null (a run that could not start)."""
    return np.array([np.nan if r[key] is None else float(r[key]) for r in rows], dtype=float)


def bootstrap_ci(values: np.ndarray, statistic: str, rng: np.random.Generator,
                 resamples: int = BOOTSTRAP_RESAMPLES) -> tuple[float | None, float | None, float | None]:
    """(estimate, lower, upper): ``statistic`` ("mean": a rate of 0/1 values; "median") of the values
    that are not NaN, and its percentile bootstrap interval at :data:`CI_LEVEL` over resamples of the
    values (one per move: a bootstrap over moves).  None where there is no value."""
    v = np.asarray(values, dtype=float)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return None, None, None
    f = np.mean if statistic == "mean" else np.median
    idx = rng.integers(0, v.size, size=(resamples, v.size))
    boot = f(v[idx], axis=1)
    q = (1.0 - CI_LEVEL) / 2.0
    lo, hi = np.quantile(boot, [q, 1.0 - q])
    return float(f(v)), float(lo), float(hi)


def _ci(values: np.ndarray, statistic: str, rng: np.random.Generator) -> dict[str, float | None]:
    est, lo, hi = bootstrap_ci(values, statistic, rng)
    return {"value": est, "lo": lo, "hi": hi}


def summarise(rows: Sequence[Mapping[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Per (configuration, planner) statistics and the paired planner comparisons, each with its 95 %
    bootstrap interval over moves (resampling the moves; ``seed`` makes the intervals reproducible)."""
    rng = np.random.default_rng(seed)
    groups = []
    for (cfg, pl), rs in _groups(rows).items():
        n = len(rs)
        started = [r for r in rs if r["crossed_plan"] is not None]
        groups.append({
            "configuration": cfg, "planner": pl, "runs": n,
            "completed": _ci(_values(rs, "completed"), "mean", rng),
            # of the runs that started: one whose plan cannot start (a fixed planner's sliders out of
            # reach of a move) has no crossing to count, and counts under "completed"
            "crossed_plan": _ci(_values(started, "crossed_plan"), "mean", rng),
            "crossed_actual": _ci(_values(started, "crossed_actual"), "mean", rng),
            "median_min_margin_plan": _ci(_values(rs, "min_type2_margin_plan"), "median", rng),
            "median_min_margin": _ci(_values(rs, "min_type2_margin"), "median", rng),
            "median_peak_orientation_error_rad": _ci(_values(rs, "peak_orientation_error_rad"), "median", rng),
            "median_peak_force_N": _ci(_values(rs, "peak_force_N"), "median", rng),
            "median_peak_carriage_acceleration_m_s2": _ci(_values(rs, "peak_carriage_acceleration_m_s2"), "median", rng),
        })
    # paired: the same sample (the same move and model) with two planners on one configuration
    paired = []
    by = {(r["sample"], r["configuration"], r["planner"], r["feedforward"], r["pid_scale"], r["mz_Nm"]): r for r in rows}
    cfgs = sorted({r["configuration"] for r in rows if r["configuration"] != "3rrr"})
    present = {r["planner"] for r in rows}
    for cfg in cfgs:
        for a, b in [p for p in PAIRS if p[0] in present and p[1] in present]:
            pairs = [(by[k], by[(k[0], cfg, b, *k[3:])]) for k in by
                     if k[1] == cfg and k[2] == a and (k[0], cfg, b, *k[3:]) in by]
            pairs = [(x, y) for x, y in pairs if x["min_type2_margin"] is not None and y["min_type2_margin"] is not None]
            if not pairs:
                continue
            ratio = np.array([y["min_type2_margin"] / x["min_type2_margin"] for x, y in pairs if x["min_type2_margin"] > 0])
            larger = np.array([float(y["min_type2_margin"] > x["min_type2_margin"]) for x, y in pairs])
            cross = np.array([float(bool(x["crossed_actual"])) - float(bool(y["crossed_actual"])) for x, y in pairs])
            paired.append({
                "configuration": cfg, "a": a, "b": b, "pairs": len(pairs),
                "b_larger_margin": _ci(larger, "mean", rng),
                "median_margin_ratio_b_over_a": _ci(ratio, "median", rng),
                "crossings_a_minus_b": _ci(cross, "mean", rng),
                "b_crosses_where_a_does_not": sum(y["crossed_actual"] and not x["crossed_actual"] for x, y in pairs),
                "a_crosses_where_b_does_not": sum(x["crossed_actual"] and not y["crossed_actual"] for x, y in pairs),
            })
    # against the 3RRR on the same moves: does each redundant robot and planner cross less often in motion?
    vs_3rrr = []
    base = {(r["sample"], r["feedforward"], r["pid_scale"], r["mz_Nm"]): r for r in rows if r["configuration"] == "3rrr"}
    for (cfg, pl), rs in _groups(rows).items():
        if cfg == "3rrr":
            continue
        pairs = [(base[k], r) for r in rs if (k := (r["sample"], r["feedforward"], r["pid_scale"], r["mz_Nm"])) in base
                 and r["crossed_actual"] is not None and base[k]["crossed_actual"] is not None]
        if pairs:
            d = np.array([float(bool(x["crossed_actual"])) - float(bool(y["crossed_actual"])) for x, y in pairs])
            vs_3rrr.append({"configuration": cfg, "planner": pl, "pairs": len(pairs),
                            "crossings_3rrr_minus_this": _ci(d, "mean", rng)})
    return {"runs": len(rows), "samples": len({r["sample"] for r in rows}), "groups": groups, "paired": paired,
            "vs_3rrr": vs_3rrr, "ci": {"level": CI_LEVEL, "resamples": BOOTSTRAP_RESAMPLES, "over": "moves", "seed": seed},
            "paper_path": bool(rows) and all(r["x0_m"] is None for r in rows),
            "mz_values": sorted({float(r["mz_Nm"]) for r in rows}), "robustness": robustness(rows, seed)}


#: What a redundant run is compared with: the 3RRR's run of the same draw (model, move) and settings.
def _setting(r: Mapping[str, Any]) -> tuple:
    return (r["sample"], r["feedforward"], r["pid_scale"], r["fx_N"], r["fy_N"], r["mz_Nm"])


def robustness(rows: Sequence[Mapping[str, Any]], seed: int = 0) -> list[dict[str, Any]]:
    """Per redundant (configuration, planner): its advantage over the 3RRR on the same draw (the
    same simulated model errors, move and disturbance): the ratio of the peak orientation errors
    (redundant / 3RRR; < 1 is an advantage), how often it holds, its median and worst value, and
    the same for the peak position error; per disturbance torque Mz as well.  The rates and medians
    carry their 95 % bootstrap intervals over the draws (``*_ci``)."""
    rng = np.random.default_rng(seed)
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
            "advantage_orientation_ci": _ci(np.array(ra) < 1.0, "mean", rng),
            "median_ratio_orientation_ci": _ci(np.array(ra), "median", rng),
            "advantage_position_ci": _ci(np.array(rp) < 1.0, "mean", rng),
            "median_ratio_position_ci": _ci(np.array(rp), "median", rng),
            "crossed_actual_ci": _ci(np.array([float(bool(r["crossed_actual"])) for _, r in pairs]), "mean", rng),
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
    for off, key, label in ((-0.2, "crossed_plan", "plan crosses type II"),
                            (0.2, "crossed_actual", "actual motion crosses type II")):
        v = np.array([e[key]["value"] or 0.0 for e in g])
        err = np.array([[v[i] - (e[key]["lo"] or 0.0), (e[key]["hi"] or 0.0) - v[i]] for i, e in enumerate(g)]).T
        ax.bar(x + off, v, 0.4, yerr=err, capsize=2, label=label + " (95 % CI)")
    ax.set_xticks(x, [f"{e['configuration']}\n{e['planner']}" for e in g], fontsize=7)
    ax.set_ylabel("fraction of moves")
    ax.set_ylim(0, max(0.05, 1.2 * max((e[k]["hi"] or 0.0) for e in g for k in ("crossed_plan", "crossed_actual"))))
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


def _g(x: float | None, scale: float = 1.0) -> str:
    return "–" if x is None else f"{x * scale:.3g}"


def _pct_ci(c: Mapping[str, Any] | None) -> str:
    """A rate and its interval as the report prints them: 12 % [10, 14], with a decimal below 10 points
    (0.4 % [0.1, 0.7]: a small rate or difference is not rounded to nothing)."""
    if not c or c.get("value") is None:
        return "–"
    v = [100.0 * c[k] + 0.0 for k in ("value", "lo", "hi")]  # + 0.0: no "-0"
    d = 1 if max(abs(x) for x in v) < 10.0 else 0
    v = [0.0 if abs(x) < 0.5 * 10.0 ** -d else x for x in v]
    return f"{v[0]:.{d}f} % [{v[1]:.{d}f}, {v[2]:.{d}f}]"


def _g_ci(c: Mapping[str, Any] | None, scale: float = 1.0) -> str:
    """A median (or ratio) and its interval, 3 significant figures: 0.725 [0.701, 0.748]."""
    if not c or c.get("value") is None:
        return "–"
    return f"{c['value'] * scale:.3g} [{c['lo'] * scale:.3g}, {c['hi'] * scale:.3g}]"


def readme_section(summary: Mapping[str, Any], rel: str) -> str:
    """The README section of one study, every number from ``summary``: random moves, or (a study
    on the paper's path) the robustness of each configuration's advantage to model errors."""
    if summary.get("paper_path"):
        return robustness_section(summary, rel)
    m = summary["manifest"]
    ci = summary["ci"]
    lines = [
        "## Beyond the paper: random moves (generated by `make study`)", "",
        f"Study `{m['study']}` ({m['study_file']}): {summary['runs']} closed-loop runs" + _limit_note(m)
        + f", {summary['samples']} random "
        f"rest-to-rest move{'s' if summary['samples'] != 1 else ''} between poses sampled in the reachable, working-mode "
        "workspace, each run by every "
        "configuration and planner (the paper's PID and disturbance). Rebuilt by `make study` "
        f"(`pkm sweep` on Dask, then `pkm sweep report`); the table is in `{rel}/runs/`. In brackets: "
        f"{100 * ci['level']:.0f} % confidence intervals, bootstrap over the moves ({ci['resamples']} resamples).", "",
    ]
    lines += [f"- {s}" for s in _baselines(summary)] + [""]
    lines += [
        "| configuration | planner | runs | completed | plan crosses type II | motion crosses type II | "
        "median min margin, plan | median min margin, motion | median peak orient. err. [mrad] | "
        "median peak carriage force [N] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in summary["groups"]:
        lines.append(f"| {e['configuration']} | {e['planner']} | {e['runs']} | {_pct_ci(e['completed'])} | "
                     f"{_pct_ci(e['crossed_plan'])} | {_pct_ci(e['crossed_actual'])} | "
                     f"{_g_ci(e['median_min_margin_plan'])} | {_g_ci(e['median_min_margin'])} | "
                     f"{_g_ci(e['median_peak_orientation_error_rad'], 1e3)} | {_g_ci(e['median_peak_force_N'])} |")
    lines += ["", "Crossing rates are of the runs that started; the margins are |det A| / (l3^3 h), of the plan and of "
              "the simulated motion."]
    if summary["paired"]:
        lines += ["", "Paired comparison (the same moves): how often planner B keeps a larger minimum margin of the "
                  "motion than planner A, the median ratio of the two, and the motion crossings A minus B.", "",
                  "| configuration | A | B | moves | B larger | median margin B / A | crossings A - B | only B crosses | "
                  "only A crosses |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for p in summary["paired"]:
            lines.append(f"| {p['configuration']} | {p['a']} | {p['b']} | {p['pairs']} | {_pct_ci(p['b_larger_margin'])} | "
                         f"{_g_ci(p['median_margin_ratio_b_over_a'])} | {_pct_ci(p['crossings_a_minus_b'])} | "
                         f"{p['b_crosses_where_a_does_not']} | {p['a_crosses_where_b_does_not']} |")
    lines += ["", "What it shows (only what the intervals support):", ""] + [f"- {s}" for s in _findings(summary)]
    for key, alt in (("cdf", "CDFs of peak orientation error, minimum margin and peak carriage force"),
                     ("crossings", "Fraction of moves whose plan and whose motion cross a type-II singularity"),
                     ("paired", "Minimum margin on the same move: gradient and optimized vs fixed")):
        if key in summary.get("figures", {}):
            lines += ["", f"![{alt}.]({rel}/{summary['figures'][key]})"]
    return "\n".join(lines) + "\n"


def _baselines(summary: Mapping[str, Any]) -> list[str]:
    """What the baselines are and how each planner starts a move, from the study file as run."""
    st = summary.get("study_settings") or {}
    fz = st.get("fixed_zeta")
    settle = st.get("gradient_settle_time")
    g = {(e["configuration"], e["planner"]): e for e in summary["groups"]}
    out = []
    if fz is not None:
        miss = [e for e in summary["groups"] if e["planner"] == "fixed"]
        reach = " ".join(f"{e['configuration']} cannot complete {_pct_ci(_complement(e['completed']))} of them."
                         for e in miss)
        out.append(f"*fixed* holds the active sliders at ({', '.join(f'{z:g}' for z in fz)}) m on every move: the "
                   "fixed-zeta baseline of docs/model.md, chosen on the paper's path and not per move, so it measures "
                   "what one placement of the sliders chosen elsewhere gives; some moves are out of its reach. " + reach)
    if any(p == "none" and c != "3rrr" for c, p in g):
        out.append("*none* on a redundant robot holds its sliders at zero: the 3RRR's geometry with the carriages' "
                   "mass, so that the value of moving the sliders is told from the value of placing them.")
    out.append("The runs' table has both measures of the legs for the motion: `min_type1_indicator`, the type-I "
               "indicator from the rank of B (zero only where a row of B vanishes: with an active slider, its leg "
               "stretched or folded and perpendicular to the slider), and `min_leg_reach`, min |sin(beta_i - theta_i)| "
               "(zero where a leg is stretched or folded, the reach limit of IK); docs/model.md.")
    out.append("Every move starts at rest, where each planner would be at rest before it: *none* and *fixed* at their "
               "sliders; *gradient* where its flow settles at the start pose"
               + (f" ({settle:g} s of eq. 22 at the frozen start pose)" if settle else " (no settling: at zeta = 0)")
               + "; *optimized* at the first knot of its profile, which it optimises with the rest.")
    return out


def _complement(c: Mapping[str, Any]) -> dict[str, float | None]:
    if c.get("value") is None:
        return dict(c)
    return {"value": 1.0 - c["value"], "lo": 1.0 - c["hi"], "hi": 1.0 - c["lo"]}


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
        f"to the 3RRR's on the same draw and Mz (< 1: smaller error); the table is in `{rel}/runs/`. In brackets: 95 % "
        "confidence intervals, bootstrap over the draws.", "",
        "| configuration | planner | draws | advantage holds (orient.) | median ratio orient. | worst ratio orient. | "
        "advantage holds (position) | median ratio pos. | worst ratio pos. | motion crosses type II |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    base = g.get(("3rrr", "none"))
    if base:
        lines.append(f"| 3rrr | none | {base['runs']} | (reference) | 1 | 1 | (reference) | 1 | 1 | "
                     f"{_pct_ci(base['crossed_actual'])} |")
    for e in summary["robustness"]:
        lines.append(f"| {e['configuration']} | {e['planner']} | {e['compared']} | {_pct_ci(e['advantage_orientation_ci'])} | "
                     f"{_g_ci(e['median_ratio_orientation_ci'])} | {_g(e['worst_ratio_orientation'])} | "
                     f"{_pct_ci(e['advantage_position_ci'])} | {_g_ci(e['median_ratio_position_ci'])} | "
                     f"{_g(e['worst_ratio_position'])} | {_pct_ci(e['crossed_actual_ci'])} |")
    lines += ["", "What it shows:", ""] + [f"- {s}" for s in _robust_findings(summary)]
    if "cdf" in summary.get("figures", {}):
        lines += ["", f"![CDFs of peak orientation error, minimum margin and peak carriage force under model errors.]"
                      f"({rel}/{summary['figures']['cdf']})"]
    return "\n".join(lines) + "\n"


def _robust_findings(summary: Mapping[str, Any]) -> list[str]:
    """Sentences that say only what the intervals over the draws support."""
    out = []
    rb = summary["robustness"]
    if not rb:
        return ["No redundant run could be compared with a 3RRR run of the same draw."]
    for e in rb:
        r = e["median_ratio_orientation_ci"]
        who = f"{e['configuration']} / {e['planner']}"
        if r["hi"] < 1.0:
            verdict = "a smaller peak orientation error than the 3RRR on the same draws"
        elif r["lo"] > 1.0:
            verdict = "a larger peak orientation error than the 3RRR on the same draws"
        else:
            verdict = "a peak orientation error the draws cannot tell from the 3RRR's"
        out.append(f"{who}: {verdict} (median ratio {_g_ci(r)}; smaller on {_pct_ci(e['advantage_orientation_ci'])} of "
                   f"the draws, worst ratio {_g(e['worst_ratio_orientation'])}).")
    if len(summary["mz_values"]) > 1:
        e = min(rb, key=lambda x: x["median_ratio_orientation"])
        out.append(f"{e['configuration']} / {e['planner']} by Mz: "
                   + ", ".join(f"{k} N m: {_g(v)}" for k, v in e["median_ratio_orientation_by_mz"].items())
                   + " (median ratio; a few draws each, no interval).")
    for e in [e for e in rb if e["not_completed"]]:
        out.append(f"{e['configuration']} / {e['planner']}: {e['not_completed']} run(s) did not complete.")
    return out


def _findings(summary: Mapping[str, Any]) -> list[str]:
    """Sentences that say only what the intervals support: a difference is stated where its interval
    excludes no difference (a rate difference 0, a ratio 1), else that the study cannot tell."""
    g = {(e["configuration"], e["planner"]): e for e in summary["groups"]}
    out = []
    base = g.get(("3rrr", "none"))
    if base:
        out.append(f"The 3RRR's plan crosses a type-II singularity on {_pct_ci(base['crossed_plan'])} of the moves and its "
                   f"motion on {_pct_ci(base['crossed_actual'])}.")
    by_cfg: dict[str, list[str]] = {}
    for v in summary.get("vs_3rrr", []):
        c = v["crossings_3rrr_minus_this"]
        if c["value"] is None:
            continue
        if c["lo"] > 0.0:
            word = f"less often (by {_pct_ci(c)} of the moves)"
        elif c["hi"] < 0.0:
            word = f"more often (by {_pct_ci(_negate(c))} of the moves)"
        else:
            word = f"no less often within the intervals (3RRR minus it: {_pct_ci(c)})"
        by_cfg.setdefault(v["configuration"], []).append(f"with *{v['planner']}* {word}")
    for cfg, parts in by_cfg.items():
        out.append(f"{cfg} crosses in motion, against the 3RRR on the same moves: " + "; ".join(parts) + ".")
    for p in summary["paired"]:
        r = p["median_margin_ratio_b_over_a"]
        if r["value"] is None:
            continue
        if r["lo"] > 1.0:
            verdict = "keeps a larger minimum margin in motion than"
        elif r["hi"] < 1.0:
            verdict = "keeps a smaller minimum margin in motion than"
        else:
            verdict = "cannot be told apart, in the median minimum margin of the motion, from"
        out.append(f"{p['configuration']}: *{p['b']}* {verdict} *{p['a']}* (median ratio {_g_ci(r)} over {p['pairs']} "
                   f"moves; larger on {_pct_ci(p['b_larger_margin'])}).")
    for (cfg, pl), e in g.items():
        if pl != "optimized":
            continue
        cp, ca = e["crossed_plan"], e["crossed_actual"]
        if cp["value"] is None or ca["value"] is None:
            continue
        gap = "more often in motion than in its plan" if ca["lo"] > cp["hi"] else "in motion about as often as in its plan"
        out.append(f"{cfg} / optimized, plan and motion: the plan crosses on {_pct_ci(cp)} of the moves and the motion "
                   f"on {_pct_ci(ca)} ({gap}); median minimum margin {_g_ci(e['median_min_margin_plan'])} planned, "
                   f"{_g_ci(e['median_min_margin'])} in motion.")
    return out


def _negate(c: Mapping[str, Any]) -> dict[str, float]:
    return {"value": -c["value"], "lo": -c["hi"], "hi": -c["lo"]}


def _study_summary(out: Path) -> dict[str, Any]:
    """Summary files and figures of the study in ``out`` (written there); returns the summary."""
    store = Store(out)
    if not store.exists():
        from pkm_sim.errors import ConfigError

        raise ConfigError(f"pkm sweep report {out}: no manifest.json there; valid: an output folder of pkm sweep")
    rows = read_table(out).to_pylist()
    m = store.manifest()
    settings: dict[str, Any] = {}
    seed = 0
    if (store.out / "study.yaml").exists():
        from .study import load_study

        st = load_study(store.out / "study.yaml")
        seed = st.seed
        settings = {"fixed_zeta": list(st.fixed_zeta),
                    "gradient_settle_time": float(st.planner_params.get("gradient.settle_time", 0.0))}
    summary = summarise(rows, seed=seed)
    summary["study_settings"] = settings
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
