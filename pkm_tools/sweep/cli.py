"""``pkm sweep``: run a design study on Dask, or report on its results.

    pkm sweep STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--serial] [--resume]
                                   [--limit N] [--chunk N] [--loop compiled|python]
    pkm sweep report DIR [DIR ...] [--doc docs/studies.md] [--headline README.md]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from pkm_sim.errors import ConfigError

__all__ = ["main", "build_parser", "STUDY_MODULES"]

#: What the studies import beyond the package's rosdep keys: the ``studies`` extra of setup.py.
STUDY_MODULES = ("dask", "distributed", "pyarrow")


def _positive(name: str):
    def conv(v: str) -> int:
        try:
            n = int(v)
        except ValueError:
            n = 0
        if n < 1:
            raise argparse.ArgumentTypeError(f"{name} has value {v!r}; valid: an integer >= 1")
        return n

    return conv


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pkm sweep", description="Run a design study (many closed-loop runs) on Dask.")
    p.add_argument("study", help="study file (YAML, see config/studies/)")
    p.add_argument("--out", required=True, help="output folder: manifest.json, runs/part-*.parquet")
    p.add_argument("--workers", type=_positive("--workers"), default=None,
                   help="worker processes of the local Dask cluster (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of an existing Dask scheduler (tcp://host:8786) instead of a local cluster")
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    p.add_argument("--resume", action="store_true", help="finish the interrupted study in --out")
    p.add_argument("--limit", type=_positive("--limit"), default=None, help="run only the first N runs of the study")
    p.add_argument("--chunk", type=_positive("--chunk"), default=None,
                   help="runs per task (default: at least 4 tasks per worker of the cluster, at most 64 runs per task)")
    p.add_argument("--loop", choices=("compiled", "python"), default="compiled",
                   help="the closed loop of the runs: compiled (one compiled call per run, the default) or python "
                        "(the readable loop of the experiment, the reference; much slower)")
    return p


def build_report_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pkm sweep report", description="Figures and summary of a study's results.")
    p.add_argument("dir", nargs="+", help="output folder(s) of pkm sweep (the docs section holds them in this order)")
    p.add_argument("--doc", default="", help="Markdown file whose 'Beyond the paper' section is regenerated ('' = none)")
    p.add_argument("--headline", default="", help="Markdown file whose studies headline block is regenerated, with --doc "
                                                  "('' = none)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv[:1] == ["report"]:
            a = build_report_parser().parse_args(argv[1:])
            from .report import make_report

            make_report([Path(d) for d in a.dir], doc=a.doc or None, headline=a.headline or None)
            return 0
        a = build_parser().parse_args(argv)
        if a.serial and (a.workers or a.scheduler):
            raise ConfigError("--serial runs in this process; valid: without --workers and --scheduler")
        if a.workers and a.scheduler:
            raise ConfigError("--workers sizes the local cluster; valid: --workers or --scheduler, not both")
        from .execute import SweepOptions, run_sweep

        return run_sweep(a.study, SweepOptions(out=Path(a.out), workers=a.workers, scheduler=a.scheduler,
                                               serial=a.serial, resume=a.resume, limit=a.limit, chunk=a.chunk,
                                               loop=a.loop))
    except KeyboardInterrupt:
        return 130
    except ModuleNotFoundError as exc:
        if exc.name not in STUDY_MODULES:
            raise
        print(f"pkm sweep: the design studies need {', '.join(STUDY_MODULES)} ({exc}); install them with "
              "pip install 'redundant_pkm[studies]' or pip install dask distributed pyarrow (docs/install.md)",
              file=sys.stderr)
        return 2
    except (ConfigError, ValueError, OSError) as exc:
        print(f"pkm sweep: {exc}", file=sys.stderr)
        return 2
