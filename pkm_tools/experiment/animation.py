"""GIF of two runs side by side (3RRR beside 3PRRR), with the type-II margin shown.

Pillow (matplotlib's own image dependency) writes the GIF; kept small: ``n_frames`` frames (default 60) at a low dpi.
Each panel draws the mechanism of the actual state, the desired path, the
platform coloured by its type-II margin, and a strip below with the margin over
time and a cursor.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image

from pkm_sim import kinematics as kin
from pkm_ros.colours import margin_colour
from pkm_sim.robot import load_robot

from .figures import draw_mechanism, run_label
from .record import RunRecord
from .spec import split_run_name

__all__ = ["frame_indices", "animate_runs"]


def frame_indices(t: np.ndarray, n_frames: int, t_dense_end: float = 0.45, dense_fraction: float = 0.7) -> np.ndarray:
    """State indices of the frames: ``dense_fraction`` of them over [0, t_dense_end] s (the move),
    the rest over the hold; strictly increasing."""
    if n_frames < 2:
        raise ValueError(f"n_frames: expected an integer >= 2, got {n_frames!r}")
    t_end = float(t[-1])
    t_dense_end = min(t_dense_end, t_end)
    nd = max(2, int(round(n_frames * dense_fraction))) if t_dense_end < t_end else n_frames
    times = np.linspace(0.0, t_dense_end, nd)
    if nd < n_frames:
        times = np.concatenate([times, np.linspace(t_dense_end, t_end, n_frames - nd + 1)[1:]])
    idx = np.unique(np.clip(np.searchsorted(t, times - 1e-12), 0, t.size - 1))
    return idx


def animate_runs(records: Sequence[RunRecord], path: str | Path, *, n_frames: int = 60, dpi: int = 80,
                 fps: int = 10) -> Path:
    """Write a GIF of ``records`` side by side (same time base expected) and return its path.

    The static parts (axes, path, margin strips) are rendered once; each frame restores that
    background and draws only the moving artists (blitting on the Agg canvas), then Pillow
    writes the GIF (``fps`` frames per second, ``dpi`` dots per inch).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recs = list(records)
    robots = [load_robot(split_run_name(r.name)[0]) for r in recs]
    t = recs[0].t
    idx = frame_indices(t, n_frames)
    fig = plt.figure(figsize=(4.0 * len(recs), 5.2), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, len(recs), height_ratios=[4, 1.2])
    axes = [fig.add_subplot(gs[0, j]) for j in range(len(recs))]
    strips = [fig.add_subplot(gs[1, j]) for j in range(len(recs))]
    for rec, ax, strip in zip(recs, axes, strips):
        ax.plot(rec.pose_desired[:, 0], rec.pose_desired[:, 1], "k--", lw=0.8)
        ax.set_aspect("equal")
        ax.set_xlim(-0.36, 0.36)
        ax.set_ylim(-0.36, 0.36)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(run_label(rec.name), fontsize=10)
        strip.semilogy(rec.t, np.maximum(rec.type2_margin, 1e-5), "k", lw=1.0)
        strip.axhline(0.05, color="tab:red", lw=0.6, ls="--")
        strip.set_xlim(0, float(t[-1]))
        strip.set_ylim(1e-4, 3)
        strip.set_xlabel("t [s]", fontsize=8)
        strip.set_ylabel("type-II margin", fontsize=8)
        strip.tick_params(labelsize=7)
    fig.tight_layout()
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    frames: list[Image.Image] = []
    for k in idx:
        canvas.restore_region(background)
        for rec, robot, ax, strip in zip(recs, robots, axes, strips):
            kk = min(int(k), rec.t.size - 1)
            m = float(rec.type2_margin[kk])
            arts = draw_mechanism(ax, robot, rec.q[kk], color="0.2", platform_color=margin_colour(m), lw=1.4)
            arts += ax.plot(rec.pose[: kk + 1, 0], rec.pose[: kk + 1, 1], color="tab:blue", lw=0.8)
            err = math.degrees(abs(float(kin.wrap_angle(rec.pose[kk, 2] - rec.pose_desired[kk, 2]))))
            arts.append(ax.text(0.02, 0.98, f"t = {rec.t[kk]:.3f} s\nmargin = {m:.3f}\n|alpha err| = {err:.2f} deg",
                                transform=ax.transAxes, va="top", fontsize=8, family="monospace"))
            arts.append(strip.axvline(rec.t[kk], color="tab:blue", lw=1.2))
            for a in arts:
                ax.draw_artist(a) if a.axes is ax else strip.draw_artist(a)
            for a in arts:
                a.remove()
        canvas.blit(fig.bbox)
        buf = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(buf[..., :3].copy()).quantize(colors=64, method=Image.Quantize.MEDIANCUT))
    plt.close(fig)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=True)
    return path
