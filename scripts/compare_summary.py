"""Compare two results/summary.json files number by number (timing fields aside).

    python scripts/compare_summary.py results/summary.json /tmp/demo/summary.json
    python scripts/compare_summary.py A B --rtol 1e-6 --rtol-optimized 1e-3

Prints the largest relative difference per run and exits 1 if any number differs by more than
its tolerance (differences below 1e-12 in SI units, rounding, are ignored): ``--rtol``
(default 1e-6) for every run, ``--rtol-optimized`` (default 1e-3) for
the optimized planner's runs (its optimizer's last digits vary from one machine state to the next).
Fields whose name says they are a time measurement (wall, seconds of CPU, dates, commands) are skipped.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Iterator

#: Words of the keys that are measurements of the machine, not of the robot (whole words of a
#: snake_case key: "saturated_steps" is the robot's).
TIMING = frozenset(("wall", "cpu", "date", "command", "elapsed", "generated", "machine", "python"))


def _is_timing(key: str) -> bool:
    return not TIMING.isdisjoint(key.lower().split("_"))


def numbers(x: Any, path: str = "") -> Iterator[tuple[str, float]]:
    """(path, value) of every number in a JSON value, timing fields skipped."""
    if isinstance(x, dict):
        for k, v in x.items():
            if not _is_timing(k):
                yield from numbers(v, f"{path}.{k}" if path else k)
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from numbers(v, f"{path}[{i}]")
    elif isinstance(x, bool) or x is None or isinstance(x, str):
        return
    elif isinstance(x, (int, float)):
        yield path, float(x)


#: Absolute floor (SI units): differences below it are rounding, whatever their relative size (the
#: constraint residuals are ~1e-14 m, rounding themselves).
ATOL = 1e-12


def rel(a: float, b: float, atol: float = ATOL) -> float:
    """Relative difference of a and b; 0 for equal values (NaN included) and below ``atol``."""
    if a == b or (math.isnan(a) and math.isnan(b)) or abs(a - b) <= atol:
        return 0.0
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", type=Path, help="a summary.json (e.g. the committed results/summary.json)")
    ap.add_argument("b", type=Path, help="another summary.json (e.g. of a fresh make demo)")
    ap.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance (default 1e-6)")
    ap.add_argument("--rtol-optimized", type=float, default=1e-3,
                    help="relative tolerance of the optimized planner's runs (default 1e-3)")
    a = ap.parse_args(argv)
    sa, sb = (json.loads(p.read_text()) for p in (a.a, a.b))
    runs_a = {r["run"]: r for r in sa.get("runs", [])}
    runs_b = {r["run"]: r for r in sb.get("runs", [])}
    bad, compared = 0, 0
    for name in sorted(set(runs_a) | set(runs_b)):
        if name not in runs_a or name not in runs_b:
            print(f"{name}: only in {a.a if name in runs_a else a.b}")
            bad += 1
            continue
        tol = a.rtol_optimized if runs_a[name].get("planner") == "optimized" else a.rtol
        na, nb = dict(numbers(runs_a[name])), dict(numbers(runs_b[name]))
        worst, where = 0.0, ""
        for k in sorted(set(na) | set(nb)):
            r = rel(na[k], nb[k]) if k in na and k in nb else math.inf
            compared += 1
            if r > worst:
                worst, where = r, k
        bad += worst > tol
        print(f"{name}: largest relative difference {worst:.2e}{f' ({where})' if where else ''}, "
              f"tolerance {tol:g}{'  BEYOND' if worst > tol else ''}")
    wa, wb = dict(numbers(sa.get("workspace_map", {}))), dict(numbers(sb.get("workspace_map", {})))
    worst = max((rel(wa[k], wb[k]) if k in wb else math.inf for k in wa), default=0.0)
    bad += worst > a.rtol
    print(f"workspace_map: largest relative difference {worst:.2e}")
    print(f"{compared} run numbers compared; {bad} runs or maps beyond tolerance")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
