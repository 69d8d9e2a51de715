"""The planner node's core, CPU per control period: this tree beside a baseline commit, interleaved.

    python bench/bench_planner_core.py                   # this tree alone, 5 rounds
    python bench/bench_planner_core.py --baseline main   # and the tree of main, alternating round by round

What the planner node calls per period (``pkm_planner.setpoints.GridSetpoints.get``: the batched
:meth:`Planner.setpoints` in grid chunks) for the 3PRRR on the paper's path with the node's default
strategy (``gradient``, config/planner.yaml) and the gradient flow's own step, 0.2 ms periods over
the 1.2 s run: the thread's CPU time per period, median of the rounds.  The baseline runs the same
measurement in its own tree (``git archive`` into a temporary folder, ``PYTHONPATH`` selecting it),
so the figures of a round are seconds apart.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

_MEASURE = """
import time
from pkm_planner.setpoints import GridSetpoints, Planner, load_planner_params
from pkm_sim.robot import robots_dir
params = load_planner_params(robots_dir().parent / "planner.yaml")
params["robot"] = "3prrr"
planner = Planner.from_params(params)
n = int(round(1.2 / 2e-4))
out = []
for rep in range(3):  # the first one loads (and, in a fresh tree, compiles) the kernels
    planner.reset()
    grid = GridSetpoints(planner, 200_000)
    t0 = time.thread_time()
    for k in range(n):
        grid.get(k)
    out.append((time.thread_time() - t0) / n * 1e6)
print("CORE", planner.strategy_name, min(out[1:]))
"""


def measure(tree: Path) -> tuple[str, float]:
    """(strategy, us of thread CPU per period) of the planner core in ``tree``."""
    r = subprocess.run([sys.executable, "-c", _MEASURE], cwd=tree, capture_output=True, text=True, timeout=1800,
                       env=dict(os.environ, PYTHONPATH=str(tree)))
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("CORE")]
    if r.returncode != 0 or not line:
        raise RuntimeError(f"the planner core in {tree} failed: {r.stderr[-2000:]}")
    _, name, us = line[-1].split()
    return name, float(us)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="", help="a commit (or branch) of this repository to measure beside this tree")
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args(argv)
    trees = {"this tree": ROOT}
    tmp = None
    if a.baseline:
        sys.path.insert(0, str(HERE))
        from side_by_side import checkout

        tmp = tempfile.TemporaryDirectory(prefix="planner_core_")
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", a.baseline], capture_output=True,
                             text=True, check=True).stdout.strip()
        trees[f"{a.baseline} ({rev})"] = checkout(rev, Path(tmp.name))
    res: dict[str, list[float]] = {k: [] for k in trees}
    strategy = ""
    for r in range(a.rounds):
        for label in (list(trees) if r % 2 == 0 else list(reversed(trees))):
            strategy, us = measure(trees[label])
            res[label].append(us)
    load = os.getloadavg()[0]
    print(f"Planner node core (GridSetpoints.get per 0.2 ms period, 3PRRR, paper path, strategy {strategy}, "
          f"config/planner.yaml), thread CPU us per period, {a.rounds} rounds interleaved, load average {load:.2f}:")
    print("| tree | median us / period | rounds |")
    print("|---|---|---|")
    for label, v in res.items():
        print(f"| {label} | {statistics.median(v):.1f} | {', '.join(f'{x:.1f}' for x in v)} |")
    if len(res) == 2:
        head, base = (statistics.median(v) for v in res.values())
        print(f"\nthis tree / baseline: {head / base:.3f} (its core {base / head:.1f}x cheaper)")
    if tmp is not None:
        tmp.cleanup()
    return res


if __name__ == "__main__":
    main()
