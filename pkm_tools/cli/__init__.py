"""``pkm``: the project's command line, standing in for the ros2cli verbs that cannot be
installed from PyPI (ros2 launch / topic / param / bag; the simulator's services through
``pkm sim`` and ``pkm disturb``).

    pkm launch [SCENARIO] [--record BAG_DIR] [--until SIM_SECONDS] [--set NODE.PARAM=VALUE] [--namespace NS]
               [--keep-running] [--log-dir LOG_DIR] [--respawn [NODE ...]] [--respawn-delay S] [--cpu-layout auto|off]
               [--no-planner] [--start-paused]
    pkm move X Y ALPHA [--duration S] [--strategy NAME] [--zeta Z1 Z2 Z3] [--allow-singular]
    pkm topic list [-t] [--wait S] | echo TOPIC [-n N] [--wait S] | hz TOPIC [--duration S] [--wait S]
    pkm disturb [--fx N] [--fy N] [--mz N_M] [--start S] [--duration S] [--ramp S] | --clear [--id ID]
    pkm sim state | pause | play | stop | step N [--wait] [--timeout S] | reset [X Y ALPHA] [--zeta Z1 Z2 Z3]
            [--branches S1 S2 S3]
    pkm param get NODE NAME | set NODE NAME VALUE [NAME VALUE ...] | list NODE
    pkm bag record BAG_DIR [--topics ...] [--until SIM_SECONDS] [--duration S] | info BAG_DIR | reindex BAG_DIR
    pkm experiment ...            (python -m pkm_tools.experiment)
    pkm sweep STUDY.yaml --out DIR [--workers N] [--scheduler ADDRESS] [--resume] [--limit N]
    pkm sweep report DIR          (design studies on Dask: pkm_tools.sweep)

Arguments are checked before anything is sent (one line, exit status 2; the service field
ranges are :mod:`pkm_sim.service_limits`, which the simulator applies too); negative
numbers are values (``pkm param set controller rotary.u_clamp_min -.inf``).

Every command talks to the node set over DDS (ROS_DOMAIN_ID and
ROS_AUTOMATIC_DISCOVERY_RANGE as usual; ``--domain-id`` overrides the first).
``--namespace NS`` (on any command) addresses the node set of ``pkm launch --namespace NS``:
relative topic, service and node names resolve under NS, and ``/clock``, ``/tf``,
``/tf_static``, ``/diagnostics`` are the set's remapped ones (``/NS/clock`` ...), as its
nodes see them.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from . import bag, disturb, launch, move, param, sim, topic
from .arguments import PkmArgumentParser, ranged

__all__ = ["main", "build_parser"]

#: The verbs of this package, in the order ``pkm --help`` lists them: each module adds its parser and runs it.
VERBS = {"launch": launch, "topic": topic, "disturb": disturb, "sim": sim, "param": param, "move": move, "bag": bag}
#: Verbs with their own parsers, to which the rest of the command line is handed untouched.
PASSED_THROUGH = {"experiment": "the paper's experiment (python -m pkm_tools.experiment ...)",
                  "sweep": "design studies on Dask (pkm sweep STUDY.yaml --out DIR | report DIR)"}


def build_parser() -> argparse.ArgumentParser:
    p = PkmArgumentParser(prog="pkm", description=__doc__.split("\n\n")[0],
                          formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain-id", type=ranged(int, 0, 232), default=None,
                   help="ROS_DOMAIN_ID, 0-232 (default: the environment's)")
    sub = p.add_subparsers(dest="cmd", required=True)
    for verb in VERBS.values():
        verb.add_parser(sub)
    for name, help_text in PASSED_THROUGH.items():
        sub.add_parser(name, help=help_text, add_help=False)
    _add_namespace_option(p, skip={*PASSED_THROUGH, "info", "reindex"})
    return p


def _add_namespace_option(parser: PkmArgumentParser, skip: set[str]) -> None:
    """``--namespace`` on ``parser`` and every sub-command that talks to a node set, at any
    level (``pkm --namespace r1 topic echo X`` = ``pkm topic echo X --namespace r1``)."""
    parser.add_argument("--namespace", metavar="NS", default=argparse.SUPPRESS,
                        help="ROS namespace of the node set (pkm launch --namespace NS); default: the root")
    for name, child in parser.subcommands.items():
        if name not in skip:
            _add_namespace_option(child, skip)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    i = 0
    while argv[i:i + 1] and argv[i] in ("--domain-id", "--namespace"):  # global options before the command
        i += 2
    if len(argv) > i and argv[i] == "experiment":  # its own options, passed through untouched
        from pkm_tools.experiment.app import run_experiment

        return int(run_experiment(argv[i + 1:]) or 0)
    if len(argv) > i and argv[i] == "sweep":  # its own options (pkm_tools.sweep.cli)
        from pkm_tools.sweep.cli import main as sweep_main

        return sweep_main(argv[i + 1:])
    args = build_parser().parse_args(argv)
    try:
        return VERBS[args.cmd].run(args)
    except KeyboardInterrupt:
        return 130
    except ValueError as exc:  # ConfigError etc.: one line, no traceback
        print(f"pkm: {exc}", file=sys.stderr)
        return 2
