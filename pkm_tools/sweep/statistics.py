"""The statistics of a study's runs: per (configuration, planner) rates and medians, the paired
planner comparisons on the same moves, the comparison with the 3RRR, and the robustness of each
configuration's advantage to model errors, each with its bootstrap interval over the moves (or
draws).
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

__all__ = ["summarise", "robustness", "bootstrap_ci", "groups_of", "BOOTSTRAP_RESAMPLES", "CI_LEVEL", "PAIRS"]


def groups_of(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    """The runs of each (configuration, planner), in the order they first appear."""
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
    for (cfg, pl), rs in groups_of(rows).items():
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
    for (cfg, pl), rs in groups_of(rows).items():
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
    for (cfg, pl), rs in groups_of(rows).items():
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
