"""The optimiser's results kept in memory and on disk, keyed by robot, path, branches, options,
start and the hash of this package's sources."""
from __future__ import annotations

import hashlib
import json
import os
import sys
import warnings
from collections import OrderedDict
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from pkm_sim.robot import RobotDescription

from ..trajectory import PosePath
from .basis import ZetaProfile
from .options import OptimizationResult, OptimizerOptions

__all__ = ["default_cache_dir", "clear_cache", "cache_key", "store", "load", "MEMORY_CACHE", "MEMORY_CACHE_SIZE"]

SOURCE_HASH = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(Path(__file__).parent.glob("*.py")))).hexdigest()[:16]
#: The results kept in memory (most recently used last): a study worker plans one move after another, so
#: the cache is bounded (a worker of a million-run study would otherwise keep every profile it planned).
MEMORY_CACHE: "OrderedDict[str, OptimizationResult]" = OrderedDict()
MEMORY_CACHE_SIZE = 256


def default_cache_dir() -> Path | None:
    """``$PKM_CACHE_DIR`` if set (empty: no disk cache), else ``<sys.prefix>/cache/redundant_pkm`` inside a
    virtual environment, else None.  Never inside the source tree."""
    env = os.environ.get("PKM_CACHE_DIR")
    if env is not None:
        return Path(env) if env else None
    if sys.prefix != getattr(sys, "base_prefix", sys.prefix):
        return Path(sys.prefix) / "cache" / "redundant_pkm"
    return None


def clear_cache() -> None:
    """Forget the in-memory results (the disk cache is left alone)."""
    MEMORY_CACHE.clear()


def cache_key(robot: RobotDescription, path: PosePath, branches, opts: OptimizerOptions, start) -> str:
    rdesc = {}
    for f in fields(robot):
        if f.name in ("description", "source"):
            continue
        v = getattr(robot, f.name)
        rdesc[f.name] = np.asarray(v).tolist() if isinstance(v, np.ndarray) else v
    doc = {"robot": rdesc, "path": path.to_params(), "branches": list(branches), "options": asdict(opts),
           "start": None if start is None else [float(v) for v in start], "source": SOURCE_HASH}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def store(cdir: Path, key: str, res: OptimizationResult) -> None:
    try:
        cdir.mkdir(parents=True, exist_ok=True)
        meta = {f.name: getattr(res, f.name) for f in fields(res) if f.name not in ("profile", "options")}
        meta["moves"] = [list(m) for m in res.profile.moves]
        tmp = cdir / f".optimized_{key[:32]}.{os.getpid()}.tmp.npz"
        np.savez(tmp, knots=res.profile.knots, bumps=res.profile.bumps, meta=json.dumps(meta))
        os.replace(tmp, cdir / f"optimized_{key[:32]}.npz")
    except OSError as exc:  # a read-only or full disk must not break planning
        warnings.warn(f"strategy 'optimized': could not write the cache in {str(cdir)!r}: {exc}", RuntimeWarning,
                      stacklevel=1)


def load(cdir: Path, key: str, robot, path, s, opts, start) -> OptimizationResult | None:
    f = cdir / f"optimized_{key[:32]}.npz"
    if not f.is_file():
        return None
    try:
        with np.load(f, allow_pickle=False) as d:
            knots, bumps, meta = d["knots"], d["bumps"], json.loads(str(d["meta"]))
        moves = tuple(tuple(float(v) for v in m) for m in meta.pop("moves"))
        meta["branches"] = tuple(meta["branches"])
        meta["best_constant_zeta"] = tuple(meta["best_constant_zeta"])
        if meta["start_zeta"] is not None:
            meta["start_zeta"] = tuple(meta["start_zeta"])
        meta.update(from_cache="disk", wall_time_s=0.0)
        return OptimizationResult(profile=ZetaProfile(moves, knots, bumps), options=opts, **meta)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warnings.warn(f"strategy 'optimized': ignoring an unreadable cache file {str(f)!r}: {exc}", RuntimeWarning,
                      stacklevel=1)
        return None
