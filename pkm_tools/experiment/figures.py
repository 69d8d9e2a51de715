"""Figures of the experiment (matplotlib, Agg backend), in the spirit of the paper's Fig. 3-7.

Every function takes run records (:class:`~pkm_tools.experiment.record.RunRecord`) keyed
by run name, writes one PNG and returns its path.  Units on the axes: mm, mrad, deg
where that reads better; the data themselves are SI.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pkm_sim import kinematics as kin
from pkm_sim.robot import BETA_IDX, POSE_IDX, THETA_IDX, ZETA_IDX, RobotDescription, load_robot

from .record import RunRecord
from .spec import split_run_name

__all__ = [
    "DPI", "CONFIG_COLORS", "PLANNER_STYLES", "draw_mechanism", "run_label",
    "workspace_figure", "tracking_figure", "efforts_figure", "margin_figure", "zeta_figure",
    "planner_comparison_figure", "workspace_map_figure", "run_dashboard",
]

DPI = 110
CONFIG_COLORS = {"3rrr": "tab:red", "prrr_2rrr": "tab:orange", "2prrr_rrr": "tab:green", "3prrr": "tab:blue"}
CONFIG_LABELS = {"3rrr": "3RRR", "prrr_2rrr": "PRRR+2RRR", "2prrr_rrr": "2PRRR+RRR", "3prrr": "3PRRR"}
PLANNER_STYLES = {"none": "-", "fixed": ":", "gradient": "-", "optimized": "--"}
CHAIN_COLORS = ("tab:purple", "tab:olive", "tab:cyan")


def run_label(run: str) -> str:
    """The title of a run in the figures, e.g. ``"3PRRR gradient +FF"`` for ``3prrr_gradient_ff``."""
    cfg, (planner, ff) = split_run_name(run)
    return f"{CONFIG_LABELS.get(cfg, cfg)} {planner}{' +FF' if ff == 'ff' else ''}"


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- mechanism drawing
def draw_mechanism(ax, robot: RobotDescription, q: np.ndarray, *, color: str = "k", alpha: float = 1.0,
                   platform_color: str | None = None, rails: bool = True, lw: float = 1.6) -> list:
    """Draw the three chains (rails, carriages A_i, links A_iB_i, B_iC_i) and the platform at q (12,)."""
    artists = []
    if rails and any(robot.prismatic_active):
        half = 0.5 * robot.stroke
        for i in range(3):
            c = robot.base_point(i)
            e = np.array([math.cos(robot.gamma[i]), math.sin(robot.gamma[i])])
            lo, hi = (c - half * e, c + half * e) if robot.prismatic_active[i] else (c, c)
            artists += ax.plot([lo[0], hi[0]], [lo[1], hi[1]], color="0.6", lw=4, alpha=0.6 * alpha,
                               solid_capstyle="butt")
    A, B, C = kin.chain_points(robot, q[POSE_IDX], q[THETA_IDX], q[BETA_IDX], q[ZETA_IDX], check_stroke=False)
    P = kin.platform_points(robot, q[POSE_IDX])
    for i in range(3):
        artists += ax.plot([A[i, 0], B[i, 0], C[i, 0]], [A[i, 1], B[i, 1], C[i, 1]], "-o", color=color, lw=lw,
                           ms=3, alpha=alpha)
        artists += ax.plot([A[i, 0]], [A[i, 1]], "s", color=color, ms=6, alpha=alpha)
    tri = np.vstack([P, P[:1]])
    pc = platform_color or color
    artists += ax.fill(tri[:, 0], tri[:, 1], color=pc, alpha=0.35 * alpha)
    artists += ax.plot(tri[:, 0], tri[:, 1], color=pc, lw=lw, alpha=alpha)
    return artists


# --------------------------------------------------------------------------- workspace (Fig. 3)
def workspace_figure(records: Mapping[str, RunRecord], panels: Sequence[str], path: Path,
                     *, t_star: float | None = None, n_grid: int = 161) -> Path:
    """Workspace slices at alpha(t*) with start and end poses, the path and the type-II locus
    (det(A) = 0) for zeta = 0 (dashed) and for each panel run's planned zeta at t* (solid).

    ``t_star`` (s): default the time of the 3RRR's smallest margin (its singularity crossing).
    """
    panels = [p for p in panels if p in records]
    ref = records.get("3rrr_none_noff") or next(iter(records.values()))
    if t_star is None:  # where the 3RRR's plan is closest to det(A) = 0
        ref_robot = load_robot(split_run_name(ref.name)[0])
        A, _ = kin.jacobian_matrices_batch(ref_robot, ref.plan_q[:, POSE_IDX], ref.plan_q[:, THETA_IDX],
                                      ref.plan_q[:, BETA_IDX])
        t_star = float(ref.t[int(np.argmin(np.abs(np.linalg.det(A))))])
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.4), squeeze=False)
    lim = 0.36
    xs = np.linspace(-lim, lim, n_grid)
    for ax, run in zip(axes[0], panels):
        rec = records[run]
        cfg, _ = split_run_name(run)
        robot = load_robot(cfg)
        k = min(int(np.searchsorted(rec.t, t_star)), rec.n_steps - 1)
        alpha = float(rec.pose_desired[k, 2])
        zeta_k = rec.plan_q[k, ZETA_IDX]
        _, _, D0 = kin.type2_locus(robot, xs, xs, alpha, np.zeros(3), check_stroke=False)
        X, Y, Dz = kin.type2_locus(robot, xs, xs, alpha, zeta_k, check_stroke=False)
        ax.contourf(X, Y, np.where(np.isfinite(Dz), 1.0, np.nan), levels=[0.5, 1.5], colors=["0.92"])
        ax.contourf(X, Y, np.abs(Dz), levels=[0.0, 0.05], colors=["mistyrose"])
        ax.contour(X, Y, D0, levels=[0.0], colors=["tab:red"], linestyles="--", linewidths=1.2)
        if np.any(zeta_k != 0.0):
            ax.contour(X, Y, Dz, levels=[0.0], colors=["tab:blue"], linewidths=1.5)
        draw_mechanism(ax, robot, rec.plan_q[0], color="0.35", alpha=0.7, lw=1.0)
        draw_mechanism(ax, robot, rec.plan_q[-1], color="0.1", alpha=0.9, lw=1.0, rails=False,
                       platform_color="tab:green")
        tri = kin.platform_points(robot, rec.plan_q[k, POSE_IDX])
        ax.fill(tri[:, 0], tri[:, 1], color="k", alpha=0.25)
        ax.plot(rec.pose_desired[:, 0], rec.pose_desired[:, 1], "k-", lw=1.0)
        ax.plot(*rec.pose_desired[0, :2], "o", color="0.35", ms=5, label="start")
        ax.plot(*rec.pose_desired[-1, :2], "o", color="tab:green", ms=5, label="end")
        ax.plot(*rec.pose_desired[k, :2], "x", color="k", ms=8, mew=2, label=f"path at t* = {t_star:.3f} s")
        ax.set_aspect("equal")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_xlabel("x [m]")
        if ax is axes[0][0]:
            ax.set_ylabel("y [m]")
        zs = ", ".join(f"{1e3 * z:.0f}" for z in zeta_k)
        ax.set_title(f"{run_label(run)}\nalpha(t*) = {math.degrees(alpha):.1f} deg, zeta = ({zs}) mm", fontsize=9)
    h0 = plt.Line2D([], [], color="tab:red", ls="--", label="det A = 0, zeta = 0")
    h1 = plt.Line2D([], [], color="tab:blue", label="det A = 0, planner's zeta(t*)")
    h2 = plt.Rectangle((0, 0), 1, 1, color="mistyrose", label="|det A|/(l3^3 h) < 0.05")
    hs, _ = axes[0][0].get_legend_handles_labels()
    fig.legend(handles=[h0, h1, h2] + hs, loc="lower center", ncol=6, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, -0.04))
    fig.suptitle("Workspace slice at the orientation of the path at t*; grey: reachable", fontsize=10)
    return _save(fig, path)


# --------------------------------------------------------------------------- tracking (Fig. 4-5)
def tracking_figure(records: Mapping[str, RunRecord], runs: Sequence[str], path: Path) -> Path:
    """Desired and actual x, y, alpha over time, and the errors, one column per run."""
    runs = [r for r in runs if r in records]
    fig, axes = plt.subplots(4, len(runs), figsize=(4.2 * len(runs), 8.5), sharex=True, squeeze=False)
    for j, run in enumerate(runs):
        rec = records[run]
        t = rec.t
        for i, (name, scale, unit) in enumerate((("x", 1e3, "mm"), ("y", 1e3, "mm"), ("alpha", 180 / math.pi, "deg"))):
            ax = axes[i][j]
            ax.plot(t, rec.pose_desired[:, i] * scale, "k--", lw=1.2, label="desired")
            ax.plot(t, rec.pose[:, i] * scale, color=CONFIG_COLORS.get(split_run_name(run)[0], "C0"), lw=1.2, label="actual")
            ax.set_ylabel(f"{name} [{unit}]")
            if i == 0:
                ax.set_title(run_label(run), fontsize=10)
                ax.legend(fontsize=8, loc="upper right")
        ax = axes[3][j]
        pe = np.hypot(*(rec.pose[:, :2] - rec.pose_desired[:, :2]).T) * 1e3
        oe = np.abs(kin.wrap_angle(rec.pose[:, 2] - rec.pose_desired[:, 2])) * 1e3
        ax.semilogy(t, np.maximum(pe, 1e-4), label="position [mm]")
        ax.semilogy(t, np.maximum(oe, 1e-4), label="orientation [mrad]")
        ax.set_ylim(1e-2, max(1.0, 2.0 * float(max(pe.max(), oe.max()))))
        ax.set_ylabel("|error|")
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(True, which="major", alpha=0.3)
    return _save(fig, path)


# --------------------------------------------------------------------------- efforts (Fig. 6-7)
def efforts_figure(records: Mapping[str, RunRecord], runs: Sequence[str], path: Path,
                   id_series: Mapping[str, tuple[np.ndarray, np.ndarray]], id_step: float) -> Path:
    """Applied torques, applied forces, and the inverse dynamics along the plan (``id_series``:
    run -> (t (M,), efforts (M, 6)) on a grid of ``id_step`` s; symlog axis), one column per run."""
    runs = [r for r in runs if r in records]
    fig, axes = plt.subplots(3, len(runs), figsize=(4.2 * len(runs), 7.5), sharex=True, squeeze=False)
    fig.suptitle("Applied efforts (rows 1-2) and inverse dynamics along the plan (row 3)", fontsize=10)
    for j, run in enumerate(runs):
        rec = records[run]
        robot = load_robot(split_run_name(run)[0])
        tt = rec.t[:-1]
        ax = axes[0][j]
        for i in range(3):
            ax.plot(tt, rec.effort[:, i], color=CHAIN_COLORS[i], lw=1.0, label=f"theta_{i + 1}")
        ax.set_ylabel("torque [N m]")
        ax.set_title(run_label(run), fontsize=10)
        ax.legend(fontsize=7, ncol=3, loc="upper right")
        ax = axes[1][j]
        if any(robot.prismatic_active):
            for i in range(3):
                if robot.prismatic_active[i]:
                    ax.plot(tt, rec.effort[:, 3 + i], color=CHAIN_COLORS[i], lw=1.0, label=f"zeta_{i + 1}")
            ax.legend(fontsize=7, ncol=3, loc="upper right")
        else:
            ax.text(0.5, 0.5, "no active slider", ha="center", va="center", transform=ax.transAxes)
        ax.set_ylabel("force [N]")
        ax = axes[2][j]
        if run in id_series:
            t_id, e_id = id_series[run]
            for i in range(3):
                ax.plot(t_id, e_id[:, i], color=CHAIN_COLORS[i], lw=1.0, label=f"torque {i + 1} [N m]")
            for i in range(3):
                if robot.prismatic_active[i]:
                    ax.plot(t_id, e_id[:, 3 + i], color=CHAIN_COLORS[i], lw=1.0, ls=":", label=f"force {i + 1} [N]")
            ax.set_yscale("symlog", linthresh=1.0)
            ax.legend(fontsize=6, ncol=2, loc="upper right")
        ax.set_ylabel(f"ID, plan ({id_step * 1e3:g} ms grid)")
        ax.set_xlabel("t [s]")
    return _save(fig, path)


# --------------------------------------------------------------------------- margin
def margin_figure(records: Mapping[str, RunRecord], runs: Sequence[str], path: Path) -> Path:
    """Type-II margin |det A|/(l3^3 h) of the actual state over time (log axis) for ``runs``."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [2, 1]})
    for run in runs:
        if run not in records:
            continue
        rec = records[run]
        cfg, (planner, ff) = split_run_name(run)
        kw = dict(color=CONFIG_COLORS.get(cfg, "k"), ls=PLANNER_STYLES.get(planner, "-"), lw=1.3,
                  alpha=0.55 if ff == "ff" else 1.0, label=run_label(run))
        for ax in axes:
            ax.semilogy(rec.t, np.maximum(rec.type2_margin, 1e-6), **kw)
    axes[0].axhline(0.05, color="0.5", lw=0.8, ls="-.")
    axes[0].set_xlabel("t [s]")
    axes[0].set_ylabel("|det A| / (l3^3 h)")
    axes[0].set_title("Type-II margin of the actual state (0 = singular)", fontsize=10)
    axes[0].legend(fontsize=7, ncol=2, loc="lower left")
    axes[1].set_xlim(0.0, 0.4)
    axes[1].set_title("during the move", fontsize=10)
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


# --------------------------------------------------------------------------- zeta(t)
def zeta_figure(records: Mapping[str, RunRecord], runs: Sequence[str], path: Path) -> Path:
    """Planned (lines) and actual (thin) slider positions over time, one panel per configuration."""
    runs = [r for r in runs if r in records and split_run_name(r)[0] != "3rrr"]
    cfgs = [c for c in CONFIG_LABELS if any(split_run_name(r)[0] == c for r in runs)]
    fig, axes = plt.subplots(1, max(len(cfgs), 1), figsize=(4.4 * max(len(cfgs), 1), 3.8), sharey=True, squeeze=False)
    for ax, cfg in zip(axes[0], cfgs):
        robot = load_robot(cfg)
        for run in runs:
            c, (planner, _) = split_run_name(run)
            if c != cfg:
                continue
            rec = records[run]
            for i in range(3):
                if not robot.prismatic_active[i]:
                    continue
                ax.plot(rec.t[:-1], rec.zeta_planned[:, i] * 1e3, color=CHAIN_COLORS[i],
                        ls=PLANNER_STYLES.get(planner, "-"), lw=1.4, label=f"zeta_{i + 1} {planner}")
                ax.plot(rec.t, rec.zeta[:, i] * 1e3, color=CHAIN_COLORS[i], lw=0.5, alpha=0.6)
        half = 0.5e3 * robot.stroke
        ax.axhspan(half, half * 1.1, color="0.85")
        ax.axhspan(-half * 1.1, -half, color="0.85")
        ax.set_title(CONFIG_LABELS[cfg], fontsize=10)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, ncol=1, loc="lower right")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"zeta [mm] (stroke +-{0.5e3 * load_robot(cfgs[0]).stroke:.1f} mm)" if cfgs else "zeta [mm]")
    fig.suptitle("Slider positions: planned (thick; dotted fixed, solid gradient, dashed optimised), actual (thin)",
                 fontsize=10)
    return _save(fig, path)


# --------------------------------------------------------------------------- planners side by side
def planner_comparison_figure(summary_runs: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Bars per configuration and planner (no feed-forward): min margin, peak orientation error,
    peak applied force, peak carriage acceleration."""
    rows = [r for r in summary_runs if not r["feedforward"]]
    metrics = (("min_type2_margin", "min type-II margin (actual)", 1.0, True),
               ("peak_orientation_error_rad", "peak orientation error [mrad]", 1e3, True),
               ("peak_force_N", "peak applied force [N]", 1.0, True),
               ("peak_id_torque_Nm", "peak ID torque [N m]", 1.0, True))
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.0 * len(metrics), 3.8))
    labels = [f"{CONFIG_LABELS.get(r['configuration'], r['configuration'])}\n{r['planner']}" for r in rows]
    colors = [CONFIG_COLORS.get(r["configuration"], "k") for r in rows]
    for ax, (key, title, scale, logy) in zip(axes, metrics):
        vals = [np.nan if r.get(key) is None else r[key] * scale for r in rows]
        ax.bar(range(len(rows)), vals, color=colors,
               hatch=None, edgecolor=["k" if r["planner"] == "gradient" else "none" for r in rows])
        ax.set_xticks(range(len(rows)))
        ax.set_xticklabels(labels, rotation=90, fontsize=7)
        ax.set_title(title, fontsize=9)
        if logy:
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle("Planners compared (no feed-forward)", fontsize=10)
    return _save(fig, path)


# --------------------------------------------------------------------------- workspace map
def workspace_map_figure(maps: Sequence[Any], path: Path) -> Path:
    """Per configuration: the type-II-free part of the workspace slice at zeta = 0 and at the best
    stroke position of each pose (``pkm_sim.workspace.WorkspaceMap`` objects)."""
    fig, axes = plt.subplots(1, len(maps), figsize=(3.6 * len(maps), 3.9), squeeze=False)
    for ax, wm in zip(axes[0], maps):
        X, Y = np.meshgrid(wm.x, wm.y)
        reach = np.where(wm.reachable_any, 1.0, np.nan)
        ax.contourf(X, Y, reach, levels=[0.5, 1.5], colors=["0.9"])
        ax.contourf(X, Y, np.where(wm.free_best, 1.0, np.nan), levels=[0.5, 1.5], colors=["lightsteelblue"])
        ax.contourf(X, Y, np.where(wm.free0, 1.0, np.nan), levels=[0.5, 1.5], colors=["tab:blue"], alpha=0.6)
        ax.contour(X, Y, np.ma.masked_invalid(wm.det0), levels=[0.0], colors=["tab:red"], linewidths=0.8)
        ax.set_aspect("equal")
        ax.set_title(f"{CONFIG_LABELS.get(wm.robot, wm.robot)}\nfree: {100 * wm.fraction_free_zeta0:.0f}% at zeta=0, "
                     f"{100 * wm.fraction_free_best:.0f}% at best zeta", fontsize=9)
        ax.set_xlabel("x [m]")
    axes[0][0].set_ylabel("y [m]")
    fig.suptitle(f"Type-II-free poses (margin >= {maps[0].threshold:g}) at alpha = "
                 f"{math.degrees(maps[0].alpha):.0f} deg: dark at zeta = 0, light at the best stroke position; "
                 "red: det A = 0 at zeta = 0", fontsize=9)
    return _save(fig, path)


# --------------------------------------------------------------------------- one run
def run_dashboard(rec: RunRecord, path: Path) -> Path:
    """One run on one page: pose tracking, errors, efforts, margin, zeta."""
    cfg, _ = split_run_name(rec.name)
    robot = load_robot(cfg)
    fig, axes = plt.subplots(3, 2, figsize=(10, 8), sharex=True)
    t = rec.t
    for i, (name, scale) in enumerate((("x [mm]", 1e3), ("y [mm]", 1e3))):
        axes[0][0].plot(t, rec.pose_desired[:, i] * scale, "k--", lw=0.8)
        axes[0][0].plot(t, rec.pose[:, i] * scale, lw=1.0, label=name)
    axes[0][0].legend(fontsize=7, loc="upper right")
    axes[0][0].set_ylabel("position [mm]")
    axes[0][1].plot(t, np.degrees(rec.pose_desired[:, 2]), "k--", lw=0.8, label="desired")
    axes[0][1].plot(t, np.degrees(rec.pose[:, 2]), lw=1.0, label="actual")
    axes[0][1].set_ylabel("alpha [deg]")
    axes[0][1].legend(fontsize=7, loc="lower right")
    for i in range(3):
        axes[1][0].plot(t[:-1], rec.effort[:, i], color=CHAIN_COLORS[i], lw=0.8, label=f"theta_{i + 1}")
        if robot.prismatic_active[i]:
            axes[1][1].plot(t[:-1], rec.effort[:, 3 + i], color=CHAIN_COLORS[i], lw=0.8, label=f"zeta_{i + 1}")
    axes[1][0].set_ylabel("torque [N m]")
    axes[1][1].set_ylabel("force [N]")
    axes[1][0].legend(fontsize=7, loc="upper right")
    axes[2][0].semilogy(t, np.maximum(rec.type2_margin, 1e-6), "k", lw=1.0)
    axes[2][0].set_ylabel("|det A|/(l3^3 h)")
    for i in range(3):
        if robot.prismatic_active[i]:
            axes[2][1].plot(t[:-1], rec.zeta_planned[:, i] * 1e3, color=CHAIN_COLORS[i], lw=1.0, label=f"zeta_{i + 1}")
    axes[2][1].set_ylabel("planned zeta [mm]")
    for ax in axes[2]:
        ax.set_xlabel("t [s]")
    fig.suptitle(f"{run_label(rec.name)} ({rec.mode}){'' if rec.completed else ' - STOPPED: ' + rec.error[:80]}",
                 fontsize=10)
    return _save(fig, path)
