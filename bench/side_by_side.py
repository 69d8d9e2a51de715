"""`make bench`'s headline figures for this tree and a baseline commit, measured side by side.

    python bench/side_by_side.py aad3e24              # 3 rounds, the baseline checked out in a temp folder
    python bench/side_by_side.py aad3e24 --rounds 5 --no-ros
    python bench/side_by_side.py aad3e24 --rounds 8 --ros-only   # the ROS loop alone, per-round ratios
    python bench/side_by_side.py 8a7d5c5 --rounds 4 --ros-only --record   # and the cost of recording

A speed claim ("within 10 % of main") means little from two runs an hour apart on a shared
machine, whose speed drifts by more than that.  This script checks the baseline out
(``git archive`` into a temporary folder), then runs the same benchmarks in both trees, in
alternating order round by round, with the same interpreter and venv (``PYTHONPATH`` selects
the tree, so ``import pkm_sim`` and the node processes take that tree's code):

- ``bench/run_all.py --quick --no-ros``: us per 1 ms period of the core step (the default
  Simulator, fast kkt_rk4, fast bdf2 at 0.25 ms), the MuJoCo ratio at matched accuracy, the
  compiled closed loop's wall time;
- ``bench/bench_ros_loop.py``: the lockstep ROS loop's control periods per wall s.

It prints, per figure, the median over the rounds in each tree and the ratio head / baseline
(for times, above 1 is slower; for rates, below 1 is slower), and for the ROS loop the ratio
within each round (the two runs of a round are a minute apart; the machine drifts more
between rounds) and their median.  A first ROS run in each tree is not counted (numba fills
the extracted tree's cache).
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: (label, regular expression on run_all's output, "time" or "rate")
FIGURES: tuple[tuple[str, str, str], ...] = (
    ("Simulator kkt_rk4 (default), us / 1 ms period", r"\| pkm_sim\.Simulator kkt_rk4 \(default\) \| 1 ms \| ([0-9.]+) \|",
     "time"),
    ("fast kkt_rk4 1 ms, us / period", r"\| fast kkt_rk4 \| 1 ms \| ([0-9.]+) \|", "time"),
    ("fast bdf2 0.25 ms, us / period", r"\| fast bdf2 \| 0\.25 ms \| ([0-9.]+) \|", "time"),
    ("MuJoCo tight / ours at matched accuracy (x)", r"per 1 ms period \(medians\): ([0-9.]+)x faster", "rate"),
    ("compiled closed loop (run_batch, N = 1), s", r"\| compiled PID \+ fast kkt_rk4 step \(run_batch, N = 1\) \| ([0-9.]+) \|",
     "time"),
)
ROS_FIGURE = ("ROS lockstep loop, control periods / wall s", r"median ([0-9.]+) control periods per wall s", "rate")
#: --record: bench_ros_loop.py --record's two rows (the runs without and with pkm launch --record)
ROS_RECORD_FIGURES: tuple[tuple[str, str, str], ...] = (
    ("ROS lockstep loop, control periods / wall s", r"\| none \| ([0-9.]+) \|", "rate"),
    ("ROS lockstep loop with --record, control periods / wall s", r"\| --record \| ([0-9.]+) \|", "rate"),
)


def headline(tables: str, doc_link: str) -> str:
    """README's lines on speed (its block ``bench-headline``, written by run_all.py --headline):
    the figures above as read from run_all's tables, a figure the run did not measure left out."""
    found = []
    for label, pattern, _ in (*FIGURES, ROS_FIGURE):
        m = re.search(pattern, tables)
        if m:
            found.append(f"{label}: {m.group(1)}")
    return f"Speed ([{doc_link}]({doc_link}), `make bench`, medians on the machine named there): " + "; ".join(found) + "."


def checkout(rev: str, dest: Path) -> Path:
    """The tree of ``rev`` (a commit of this repository) extracted into ``dest``."""
    tar = dest / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(tar), rev], check=True)
    tree = dest / "tree"
    tree.mkdir()
    with tarfile.open(tar) as t:
        t.extractall(tree, filter="data")
    tar.unlink()
    return tree


def _run(tree: Path, args: list[str], timeout: float) -> str:
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} in {tree} failed ({r.returncode}):\n{r.stderr[-3000:]}")
    return r.stdout


def measure(tree: Path, ros: bool, ros_until: float, core: bool = True, record: bool = False) -> dict[str, float]:
    """One round of the figures in ``tree`` (nan where its output lacks one; ``core`` False:
    only the ROS loop; ``record``: the ROS loop without and with ``--record``)."""
    out: dict[str, float] = {}
    if core:
        text = _run(tree, ["bench/run_all.py", "--quick", "--no-ros",
                           *(["--no-sweep"] if _has_flag(tree, "--no-sweep") else [])], 1800)
        for label, pat, _ in FIGURES:
            m = re.search(pat, text)
            out[label] = float(m.group(1)) if m else float("nan")
    if ros:
        text = _run(tree, ["bench/bench_ros_loop.py", "--until", str(ros_until), "--repeat", "1",
                           *(["--record"] if record else [])], 900)
        for label, pat, _ in (ROS_RECORD_FIGURES if record else (ROS_FIGURE,)):
            m = re.search(pat, text)
            out[label] = float(m.group(1)) if m else float("nan")
    return out


def _has_flag(tree: Path, flag: str) -> bool:
    return f'"{flag}"' in (tree / "bench/run_all.py").read_text()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("baseline", help="commit to compare against (e.g. main's commit before a change)")
    ap.add_argument("--rounds", type=int, default=3, help="rounds, each measuring both trees (default 3)")
    ap.add_argument("--no-ros", action="store_true", help="skip the ROS lockstep loop")
    ap.add_argument("--ros-until", type=float, default=0.6, help="s of sim time per ROS loop run (default 0.6)")
    ap.add_argument("--ros-only", action="store_true",
                    help="only the ROS lockstep loop (cheap rounds: use many, e.g. --rounds 8)")
    ap.add_argument("--record", action="store_true",
                    help="the ROS loop without and with pkm launch --record in each tree (bench_ros_loop.py --record): "
                         "the recorded rate, and the cost of recording in each tree")
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {a.rounds}")
    if a.ros_only and a.no_ros:
        ap.error("--ros-only and --no-ros exclude each other")
    if a.record and a.no_ros:
        ap.error("--record and --no-ros exclude each other")
    ros_figures = ROS_RECORD_FIGURES if a.record else (ROS_FIGURE,)
    figures = (() if a.ros_only else FIGURES) + (() if a.no_ros else ros_figures)
    with tempfile.TemporaryDirectory(prefix="pkm_side_by_side_") as tmp:
        base = checkout(a.baseline, Path(tmp))
        trees = {"baseline": base, "head": ROOT}
        got: dict[str, list[dict[str, float]]] = {"baseline": [], "head": []}
        if not a.no_ros:  # a first run in each tree, not counted: numba fills the fresh tree's cache
            for name in trees:
                measure(trees[name], True, a.ros_until, core=False, record=a.record)
        for r in range(a.rounds):
            order = ("baseline", "head") if r % 2 == 0 else ("head", "baseline")
            for name in order:
                got[name].append(measure(trees[name], not a.no_ros, a.ros_until, core=not a.ros_only, record=a.record))
                print(f"round {r + 1}/{a.rounds}: {name} done", file=sys.stderr, flush=True)
    head_rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True).stdout.strip()
    print(f"Side by side: head {head_rev} (working tree) against baseline {a.baseline}, {a.rounds} rounds "
          f"in alternating order, load average {os.getloadavg()[0]:.2f}; medians over the rounds")
    print("| figure | baseline | head | head / baseline | head is |\n|---|---|---|---|---|")
    for label, _, kind in figures:
        b = statistics.median(g[label] for g in got["baseline"])
        h = statistics.median(g[label] for g in got["head"])
        ratio = h / b if b else float("nan")
        change = (ratio - 1.0) if kind == "time" else (1.0 / ratio - 1.0 if ratio else float("nan"))
        word = "slower" if change > 0 else "faster"
        print(f"| {label} | {b:.4g} | {h:.4g} | {ratio:.3f} | {100 * abs(change):.1f} % {word} |")
    if not a.no_ros:  # the machine drifts between rounds: the ratio within each round pairs best
        for label, _, _ in ros_figures:
            pairs = [h[label] / b[label] for h, b in zip(got["head"], got["baseline"]) if b[label]]
            if pairs:
                print(f"{label}: head / baseline per round {', '.join(f'{x:.2f}' for x in pairs)}; "
                      f"median {statistics.median(pairs):.3f}")
    if a.record:  # within a tree, the two runs of a round are seconds apart: the cost of recording
        rec, none = ROS_RECORD_FIGURES[1][0], ROS_RECORD_FIGURES[0][0]
        for name in ("baseline", "head"):
            r = [g[rec] / g[none] for g in got[name] if g[none]]
            if r:
                print(f"{name}: recorded / unrecorded rate per round {', '.join(f'{x:.2f}' for x in r)}; "
                      f"median {statistics.median(r):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
