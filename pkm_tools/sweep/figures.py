"""The figures of a study: CDFs of the figures of merit, the crossing rates with their intervals,
and the minimum margins of two planners on the same moves."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .statistics import groups_of

__all__ = ["study_figures"]

_CDF = (("peak_orientation_error_rad", "peak orientation error [mrad]", 1e3, True),
        ("min_type2_margin", "minimum type-II margin of the motion", 1.0, True),
        ("peak_force_N", "peak carriage force [N]", 1.0, True))



def study_figures(rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any], out: Path) -> dict[str, str]:
    """fig_cdf.png, fig_crossings.png and (with more than one planner) fig_paired.png in ``out``;
    returns their names by key (cdf, crossings, paired)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs: dict[str, str] = {}
    groups = groups_of(rows)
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
