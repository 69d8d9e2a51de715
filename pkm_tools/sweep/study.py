"""Study files of ``pkm sweep``: schema, validation, and the runs they name.

A study is a YAML mapping (SI units, radians; see ``config/studies/*.yaml``)::

    name: random_moves            # required, a word
    description: ...              # optional
    seed: 20261217                # required, integer >= 0: with the run index, everything a run needs
    samples: 20                   # random draws (default 1): each draw is one move + one value of every
                                  #   {uniform: [lo, hi]} entry, shared by all the runs of the draw (paired)
    configurations: [3rrr, prrr_2rrr, 2prrr_rrr, 3prrr]
    planners: [none, fixed, gradient, optimized]   # of the redundant configurations (none: sliders at 0); the 3RRR runs 'none'
    feedforward: false            # or [false, true] (a product axis)
    control_period: 2.0e-4        # s
    fixed_zeta: [0.10, -0.05, 0.02]          # m, the fixed planner's sliders (default docs/model.md)
    planner_params: {}            # flat config/planner.yaml keys, e.g. {gradient.gain: 5.0}
    pid: {scale: 1.0, params: {}} # scale: factor on every P, I, D gain; params: config/controller.yaml keys
    disturbance: {fx: 0.0, fy: 0.0, mz: 0.2, start: 0.0, duration: null}   # N, N, N m; s
    move: {type: paper}           # the paper's path (1.2 s), or
    move: {type: random, x: [lo, hi], y: [lo, hi], alpha: [lo, hi], time: [lo, hi], hold: 0.3,
           min_distance: 0.05, min_margin: 0.05, min_leg_reach: 0.2}   # the last two: at the rest poses only
    model: {scale: {m1: ..., l2: ...}, offset: {...}}   # the simulated robot only

A number entry may be a list (a product axis: every value is run) or ``{uniform: [lo, hi]}``
(drawn per sample).  Run index ``r`` is ``sample * n_combinations + combination``: the first N
runs are whole draws, and a run depends on (seed, r) only, never on workers or chunking.

Random moves: two poses drawn uniformly in the ranges, accepted when they are at least
``min_distance`` apart, both are reachable in the working mode (the default IK branches) at
mid-stroke, zeta = 0 (the 3RRR, and where every redundant planner but the fixed one starts;
the four robots share that geometry), where they have a leg reach measure |sin(beta_i - theta_i)|
>= ``min_leg_reach`` and a type-II margin >= ``min_margin`` (the robot rests there), and every point
of the straight line between them is reachable there too (else the move does not exist for the
3RRR).  Nothing else is asked of the line: it may come near or cross a type-I or type-II
singularity, since that is what the study measures.  Nor is anything asked of the fixed
planner's slider positions: where its sliders cannot reach a pose of the move, its run says so
(``completed`` false and the reason in ``error``, or the large errors of a held setpoint).
Asking that every robot and start could rest at both ends would select moves away from the
3RRR's type-II locus (docs/scaling.md).
"""
from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pkm_sim.errors import ConfigError
from pkm_tools.experiment.spec import CONFIGURATIONS, FIXED_ZETA, REDUNDANT_PLANNERS, RunSpec

__all__ = ["Study", "RunParams", "load_study", "study_from_dict", "MODEL_KEYS"]

#: RobotDescription fields a study may perturb (kg, kg m^2, m).
MODEL_KEYS: tuple[str, ...] = ("m1", "m2", "m3", "mn", "In", "l2", "l3", "h", "a")
_TOP = {"name", "description", "seed", "samples", "configurations", "planners", "feedforward", "control_period",
        "fixed_zeta", "planner_params", "pid", "disturbance", "move", "model"}
_PID = {"scale", "params"}
_DIST = {"fx", "fy", "mz", "start", "duration"}
_MOVE = {"paper": {"type", "duration"},
         "random": {"type", "x", "y", "alpha", "time", "hold", "min_distance", "min_margin", "min_leg_reach"}}
_LINE_POINTS = 12  # points per straight line checked for reach
_PROBE = 512  # candidate pose pairs of the validation probe
_ID_GRID = 1e-3  # s, move times and holds are whole ms (a multiple of every control period used)


@dataclass(frozen=True)
class Uniform:
    lo: float
    hi: float


class _Src:
    """Error messages that name the file and the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, key: str, value: Any, valid: str) -> ConfigError:
        return ConfigError(f"{self.source}: key {key!r} has value {value!r}; valid: {valid}")

    def number(self, key: str, v: Any, *, lo: float | None = None, lo_open: bool = False, unit: str = "") -> float:
        u = f" ({unit})" if unit else ""
        bound = "" if lo is None else (f" > {lo:g}" if lo_open else f" >= {lo:g}")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(key, v, f"a finite number{bound}{u}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self.err(key, v, f"a number{bound}{u}")
        return float(v)

    def entry(self, key: str, v: Any, **kw: Any) -> list[float] | Uniform:
        """A number, a non-empty list of numbers (product axis) or {uniform: [lo, hi]}."""
        unit = kw.get("unit", "")
        if isinstance(v, Mapping):
            if set(v) != {"uniform"}:
                raise self.err(key, v, f"a number, a non-empty list of numbers or {{uniform: [lo, hi]}} ({unit})")
            r = v["uniform"]
            if not isinstance(r, (list, tuple)) or len(r) != 2:
                raise self.err(f"{key}.uniform", r, "two numbers [lo, hi] with lo <= hi")
            lo, hi = (self.number(f"{key}.uniform", x, **kw) for x in r)
            if lo > hi:
                raise self.err(f"{key}.uniform", r, "a non-empty range [lo, hi] with lo <= hi")
            return Uniform(lo, hi)
        if isinstance(v, (list, tuple)):
            if not v:
                raise self.err(key, v, f"a non-empty list of numbers ({unit})")
            return [self.number(key, x, **kw) for x in v]
        return [self.number(key, v, **kw)]

    def range(self, key: str, v: Any, **kw: Any) -> tuple[float, float]:
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise self.err(key, v, f"a range [lo, hi] of two numbers ({kw.get('unit', '')})")
        lo, hi = (self.number(key, x, **kw) for x in v)
        if lo > hi:
            raise self.err(key, v, "a non-empty range [lo, hi] with lo <= hi")
        return lo, hi

    def keys(self, section: str, d: Any, valid: set[str]) -> Mapping[str, Any]:
        if d is None:
            return {}
        if not isinstance(d, Mapping):
            raise self.err(section, d, f"a mapping with keys {sorted(valid)}")
        unknown = set(d) - valid
        if unknown:
            where = f"in {section!r}" if section else "at the top level"
            raise ConfigError(f"{self.source}: unknown key(s) {sorted(unknown)} {where}; valid: {sorted(valid)}")
        return d


@dataclass(frozen=True)
class RunParams:
    """Everything one run needs, derived from (study seed, run index)."""

    run: int
    sample: int
    configuration: str
    planner: str
    feedforward: bool
    pid_scale: float
    wrench: tuple[float, float, float]
    move_start: tuple[float, float, float] | None  # None: the paper's path
    move_end: tuple[float, float, float] | None
    move_time: float
    hold: float
    duration: float
    model_scale: dict[str, float] = field(default_factory=dict)
    model_offset: dict[str, float] = field(default_factory=dict)

    def columns(self) -> dict[str, Any]:
        """The run's parameters as table columns (SI, rad)."""
        s = self.move_start or (math.nan,) * 3
        e = self.move_end or (math.nan,) * 3
        out: dict[str, Any] = {
            "run": self.run, "sample": self.sample, "configuration": self.configuration, "planner": self.planner,
            "feedforward": self.feedforward, "pid_scale": self.pid_scale,
            "fx_N": self.wrench[0], "fy_N": self.wrench[1], "mz_Nm": self.wrench[2],
            "x0_m": s[0], "y0_m": s[1], "alpha0_rad": s[2], "x1_m": e[0], "y1_m": e[1], "alpha1_rad": e[2],
            "move_time_s": self.move_time, "hold_s": self.hold,
        }
        for k in MODEL_KEYS:
            out[f"model_scale_{k}"] = self.model_scale.get(k, 1.0)
            out[f"model_offset_{k}"] = self.model_offset.get(k, 0.0)
        return out


@dataclass
class Study:
    """A validated study (see the module docstring)."""

    source: str
    name: str
    description: str
    seed: int
    samples: int
    pairs: list[tuple[str, str]]  # (configuration, planner)
    axes: dict[str, list[Any]]  # product axes besides the pairs, in enumeration order
    uniforms: dict[str, Uniform]  # drawn per sample, in this order
    control_period: float
    fixed_zeta: tuple[float, float, float]
    planner_params: dict[str, Any]
    pid_params: dict[str, Any]
    dist_start: float
    dist_duration: float | None
    move: dict[str, Any]
    raw: dict[str, Any]

    # ---------------------------------------------------------------- enumeration
    @functools.cached_property
    def combinations(self) -> list[dict[str, Any]]:
        names = list(self.axes)
        return [{"configuration": c, "planner": p, **dict(zip(names, vals))}
                for (c, p) in self.pairs for vals in itertools.product(*(self.axes[n] for n in names))]

    @property
    def n_runs(self) -> int:
        return self.samples * len(self.combinations)

    def draws(self, sample: int) -> dict[str, Any]:
        """The random part of one sample: its move and its uniform values (the same for all its runs)."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sample, 1)))
        vals = {k: float(rng.uniform(u.lo, u.hi)) for k, u in self.uniforms.items()}
        if self.move["type"] == "random":
            vals["move"] = sample_move(self, np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sample, 0))))
        return vals

    def run(self, index: int, draws: Mapping[str, Any] | None = None) -> RunParams:
        """The parameters of run ``index`` (0 <= index < n_runs)."""
        combos = self.combinations
        if not 0 <= index < self.n_runs:
            raise IndexError(f"run {index} outside [0, {self.n_runs})")
        sample, c = divmod(int(index), len(combos))
        d = self.draws(sample) if draws is None else draws
        v = {**combos[c], **{k: x for k, x in d.items() if k != "move"}}
        if self.move["type"] == "random":
            (start, end, t_move) = d["move"]
            hold = self.move["hold"]
        else:
            start = end = None
            t_move, hold = 0.3, self.move["duration"] - 0.3
        return RunParams(
            run=int(index), sample=sample, configuration=v["configuration"], planner=v["planner"],
            feedforward=bool(v["feedforward"]), pid_scale=float(v["pid.scale"]),
            wrench=(float(v["disturbance.fx"]), float(v["disturbance.fy"]), float(v["disturbance.mz"])),
            move_start=start, move_end=end, move_time=float(t_move), hold=float(hold),
            duration=_whole_ms(t_move + hold) if start is not None else float(self.move["duration"]),
            model_scale={k: float(v[f"model.scale.{k}"]) for k in MODEL_KEYS if f"model.scale.{k}" in v},
            model_offset={k: float(v[f"model.offset.{k}"]) for k in MODEL_KEYS if f"model.offset.{k}" in v},
        )

    def spec(self, p: RunParams) -> RunSpec:
        """The experiment's RunSpec of a run (nominal settings; the path and the model are apart)."""
        return RunSpec(p.configuration, p.planner, p.feedforward, duration=p.duration,
                       control_period=self.control_period, disturbance_wrench=p.wrench,
                       disturbance_start=self.dist_start, disturbance_duration=self.dist_duration,
                       fixed_zeta=self.fixed_zeta)


def _whole_ms(t: float) -> float:
    return round(t / _ID_GRID) * _ID_GRID


# ------------------------------------------------------------------------ random moves
@functools.lru_cache(maxsize=None)
def nominal_robot(configuration: str):
    """The bundled description of ``configuration``, read once per process (a worker reads each
    file once, not once per task: parsing the YAML costs more than drawing a move)."""
    from pkm_sim.robot import load_robot

    return load_robot(configuration)


def _accept(study: "Study", starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(N,) which candidate moves meet the workspace conditions of the module docstring."""
    from pkm_sim import kinematics as kin

    m = study.move
    n = starts.shape[0]
    ok = np.hypot(*(ends[:, :2] - starts[:, :2]).T) >= m["min_distance"]
    s = np.linspace(0.0, 1.0, _LINE_POINTS)
    line = starts[:, None, :] + s[None, :, None] * (ends - starts)[:, None, :]  # (N, L, 3)
    for cfg in sorted({c for c, _ in study.pairs}):
        robot = nominal_robot(cfg)
        ev = kin.evaluate_grid(robot, line.reshape(-1, 3), np.zeros(3), robot.default_branches)
        reach = ev.reachable.reshape(n, -1)
        t1 = np.nan_to_num(ev.leg_reach.reshape(n, -1), nan=0.0)[:, [0, -1]]
        mg = np.nan_to_num(ev.type2_margin.reshape(n, -1), nan=0.0)[:, [0, -1]]
        ok &= reach.all(axis=1) & (t1 >= m["min_leg_reach"]).all(axis=1) & (mg >= m["min_margin"]).all(axis=1)
    return ok


def _candidates(study: "Study", rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    m = study.move
    lo = np.array([m["x"][0], m["y"][0], m["alpha"][0]])
    hi = np.array([m["x"][1], m["y"][1], m["alpha"][1]])
    return rng.uniform(lo, hi, size=(n, 3)), rng.uniform(lo, hi, size=(n, 3))


def sample_move(study: "Study", rng: np.random.Generator, batch: int = 64, max_batches: int = 500
                ) -> tuple[tuple[float, ...], tuple[float, ...], float]:
    """One random rest-to-rest move (start pose, end pose, move time s) from ``rng``: rejection
    sampling in batches of ``batch`` candidate pairs; the first accepted pair is taken."""
    for _ in range(max_batches):
        a, b = _candidates(study, rng, batch)
        t = rng.uniform(*study.move["time"], size=batch)
        idx = np.flatnonzero(_accept(study, a, b))
        if idx.size:
            i = int(idx[0])
            return tuple(float(v) for v in a[i]), tuple(float(v) for v in b[i]), max(_whole_ms(float(t[i])), _ID_GRID)
    raise ConfigError(f"{study.source}: key 'move': no move accepted in {batch * max_batches} candidates")


# ------------------------------------------------------------------------ loading
def load_study(path: str | Path) -> Study:
    """Read and validate a study file (errors name the file and the key)."""
    from pkm_sim.config_files import load_config_yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"study file {str(p)!r} does not exist")
    data = load_config_yaml(p, "study file")  # a syntax error: one line, with its line and column
    return study_from_dict(data, source=str(p))


def study_from_dict(data: Any, source: str = "<study>") -> Study:
    """Validate a parsed study (see the module docstring); runs nothing."""
    from pkm_tools.experiment.runs import default_controller_config, ensure_strategies, planner_parameters

    S = _Src(source)
    d = S.keys("", data, _TOP)
    for req in ("name", "seed", "configurations", "planners"):
        if req not in d:
            raise ConfigError(f"{source}: missing key {req!r}")
    name = d["name"]
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise S.err("name", name, "a word of letters, digits, '_' and '-'")
    seed = d["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise S.err("seed", seed, "an integer >= 0")
    samples = d.get("samples", 1)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise S.err("samples", samples, "an integer >= 1")
    cfgs = d["configurations"]
    if not isinstance(cfgs, list) or not cfgs or any(c not in CONFIGURATIONS for c in cfgs) or len(set(cfgs)) < len(cfgs):
        raise S.err("configurations", cfgs, f"a non-empty list of distinct names from {list(CONFIGURATIONS)}")
    available = ["none"] + [p for p in REDUNDANT_PLANNERS if p in ensure_strategies()]
    pls = d["planners"]
    if not isinstance(pls, list) or not pls or any(p not in available for p in pls) or len(set(pls)) < len(pls):
        raise S.err("planners", pls, f"a non-empty list of distinct planners from {available} "
                                     "(the 3RRR always runs 'none'; 'none' on a redundant robot: its sliders at zero)")
    pairs = [(c, "none") if c == "3rrr" else (c, p) for c in cfgs for p in (["none"] if c == "3rrr" else pls)]
    ff = d.get("feedforward", False)
    ffs = ff if isinstance(ff, list) else [ff]
    if not ffs or not all(isinstance(x, bool) for x in ffs):
        raise S.err("feedforward", ff, "true, false or a non-empty list of them")
    cp = S.number("control_period", d.get("control_period", 2e-4), lo=0.0, lo_open=True, unit="s")
    fz = d.get("fixed_zeta", list(FIXED_ZETA))
    if not isinstance(fz, list) or len(fz) != 3:
        raise S.err("fixed_zeta", fz, "three slider positions (m)")
    fixed_zeta = tuple(S.number("fixed_zeta", z, unit="m") for z in fz)

    axes: dict[str, list[Any]] = {"feedforward": list(ffs)}
    uniforms: dict[str, Uniform] = {}

    def add(key: str, entry: list[float] | Uniform) -> None:
        if isinstance(entry, Uniform):
            uniforms[key] = entry
        else:
            axes[key] = entry

    pid = S.keys("pid", d.get("pid"), _PID)
    add("pid.scale", S.entry("pid.scale", pid.get("scale", 1.0), lo=0.0, lo_open=True, unit="unit-free factor"))
    pid_params = dict(pid.get("params") or {})
    try:
        default_controller_config().with_params(pid_params)
    except (ValueError, ConfigError) as exc:
        raise ConfigError(f"{source}: key 'pid.params': {exc}") from None
    dist = S.keys("disturbance", d.get("disturbance"), _DIST)
    for k, unit, default in (("fx", "N", 0.0), ("fy", "N", 0.0), ("mz", "N m", 0.2)):
        add(f"disturbance.{k}", S.entry(f"disturbance.{k}", dist.get(k, default), unit=unit))
    d_start = S.number("disturbance.start", dist.get("start", 0.0), lo=0.0, unit="s")
    d_dur = dist.get("duration")
    d_dur = None if d_dur is None else S.number("disturbance.duration", d_dur, lo=0.0, lo_open=True, unit="s")

    model = S.keys("model", d.get("model"), {"scale", "offset"})
    for kind in ("scale", "offset"):
        sec = S.keys(f"model.{kind}", model.get(kind), set(MODEL_KEYS))
        for k in MODEL_KEYS:
            if k in sec:
                add(f"model.{kind}.{k}", S.entry(f"model.{kind}.{k}", sec[k], **(
                    {"lo": 0.0, "lo_open": True, "unit": "unit-free factor"} if kind == "scale" else
                    {"unit": "kg, kg m^2 or m"})))

    mv = d.get("move", {"type": "paper"})
    if not isinstance(mv, Mapping) or mv.get("type") not in _MOVE:
        raise S.err("move.type", mv.get("type") if isinstance(mv, Mapping) else mv, f"one of {sorted(_MOVE)}")
    S.keys("move", mv, _MOVE[mv["type"]])
    move: dict[str, Any] = {"type": mv["type"]}
    if mv["type"] == "paper":
        move["duration"] = S.number("move.duration", mv.get("duration", 1.2), lo=0.3, unit="s (the move takes 0.3 s)")
    else:
        for k in ("x", "y", "alpha", "time"):
            if k not in mv:
                raise ConfigError(f"{source}: missing key 'move.{k}' (a range [lo, hi])")
        move["x"] = S.range("move.x", mv["x"], unit="m")
        move["y"] = S.range("move.y", mv["y"], unit="m")
        move["alpha"] = S.range("move.alpha", mv["alpha"], unit="rad")
        move["time"] = S.range("move.time", mv["time"], lo=0.0, lo_open=True, unit="s")
        move["hold"] = S.number("move.hold", mv.get("hold", 0.3), lo=0.0, unit="s")
        move["min_distance"] = S.number("move.min_distance", mv.get("min_distance", 0.0), lo=0.0, unit="m")
        move["min_margin"] = S.number("move.min_margin", mv.get("min_margin", 0.05), lo=0.0, unit="unit-free")
        move["min_leg_reach"] = S.number("move.min_leg_reach", mv.get("min_leg_reach", 0.2), lo=0.0, unit="unit-free")

    pp = d.get("planner_params") or {}
    if not isinstance(pp, Mapping):
        raise S.err("planner_params", pp, "a mapping of flat config/planner.yaml keys, e.g. {gradient.gain: 5.0}")
    defaults = planner_parameters(RunSpec("3prrr", "fixed", False))
    bad = sorted(k for k in pp if k not in defaults or k.startswith("path.") or "." not in k)
    if bad:
        valid = sorted(k for k in defaults if "." in k and not k.startswith(("path.", "fixed.")))
        raise ConfigError(f"{source}: unknown key(s) {bad} in 'planner_params'; valid: {valid}")

    study = Study(source=source, name=name, description=str(d.get("description", "")), seed=seed, samples=samples,
                  pairs=pairs, axes=axes, uniforms=uniforms, control_period=cp, fixed_zeta=fixed_zeta,
                  planner_params=dict(pp), pid_params=pid_params, dist_start=d_start, dist_duration=d_dur,
                  move=move, raw=dict(d))
    _check_runs(study, S)
    return study


def _check_runs(study: Study, S: _Src) -> None:
    """Checks that need the whole study: run specs valid, random moves possible."""
    # every combination's RunSpec with the shortest and the longest move (durations, periods)
    if study.move["type"] == "random":
        probe_rng = np.random.default_rng(np.random.SeedSequence(study.seed, spawn_key=(2**31,)))
        a, b = _candidates(study, probe_rng, _PROBE)
        if not _accept(study, a, b).any():
            m = study.move
            raise ConfigError(
                f"{study.source}: key 'move': no move with x in {list(m['x'])} m, y in {list(m['y'])} m, alpha in "
                f"{list(m['alpha'])} rad meets the workspace (reachable along the line for "
                f"{sorted({c for c, _ in study.pairs})} in their working modes at zeta = 0, leg reach measure >= "
                f"{m['min_leg_reach']} and type-II margin >= {m['min_margin']} at both ends, length >= "
                f"{m['min_distance']} m) in {_PROBE} candidates; "
                "valid: ranges inside the reachable workspace, e.g. x, y in [-0.2, 0.2] m, alpha in [0.2, 0.8] rad")
        durations = [_whole_ms(t + study.move["hold"]) for t in study.move["time"]]
    else:
        durations = [study.move["duration"]]
    for combo in study.combinations[:1] + study.combinations[-1:]:
        for dur in durations:
            try:
                RunSpec(combo["configuration"], combo["planner"], bool(combo["feedforward"]), duration=max(dur, _ID_GRID),
                        control_period=study.control_period, disturbance_start=study.dist_start,
                        disturbance_duration=study.dist_duration, fixed_zeta=study.fixed_zeta)
            except ConfigError as exc:
                raise ConfigError(f"{study.source}: {exc}") from None


def perturbed_robot(nominal: Any, p: RunParams) -> Any:
    """The simulated robot of a run: the nominal description with the model scale and offset."""
    if not p.model_scale and not p.model_offset:
        return nominal
    vals = {k: getattr(nominal, k) * p.model_scale.get(k, 1.0) + p.model_offset.get(k, 0.0)
            for k in set(p.model_scale) | set(p.model_offset)}
    bad = {k: v for k, v in vals.items() if not v > 0}
    if bad:
        raise ConfigError(f"run {p.run}: perturbed model {bad}; valid: every mass, inertia and length > 0")
    return dataclasses.replace(nominal, **vals)
