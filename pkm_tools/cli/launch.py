"""``pkm launch``: the node set as processes (:func:`pkm_tools.launch.launch`), its end on stderr."""
from __future__ import annotations

import argparse
import sys
from typing import Any

from .arguments import ranged, yaml_float
from .ros_session import namespace_of

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    s = sub.add_parser("launch", help="start simulator, planner and controller as processes")
    s.add_argument("scenario", nargs="?", default=None,
                   help="scenario YAML (ROS 2 parameter file) or a name in config/scenarios (default paper_3prrr)")
    s.add_argument("--record", metavar="BAG_DIR", help="record every topic into a new rosbag2 MCAP bag")
    s.add_argument("--until", metavar="SIM_SECONDS", type=ranged(yaml_float, 0.0, 1e9, open_lo=True, what="s"),
                   help="stop at this sim time (s, > 0); replaces the scenario's end_time (earlier or later)")
    s.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE",
                   help="override a parameter, e.g. --set controller.feedforward=true (repeatable)")
    s.add_argument("--log-dir", help="write each node's output to LOG_DIR/<node>.log")
    s.add_argument("--keep-running", action="store_true", help="do not exit when the simulation finishes")
    s.add_argument("--respawn", nargs="*", metavar="NODE", default=None,
                   help="restart these nodes (planner, controller; none given: both) when their process exits; "
                        "default: the scenario's launcher section (the simulator is never respawned)")
    s.add_argument("--respawn-delay", type=float, metavar="S", default=None,
                   help="wall s between a node's exit and its restart (default: the scenario's, else 1)")
    s.add_argument("--no-planner", action="store_true",
                   help="leave the planner out: the controller follows trajectory_msgs/JointTrajectory on "
                        "pkm/joint_trajectory (a planner of your own)")
    s.add_argument("--start-paused", action="store_true", help="start paused (pkm sim play starts the simulation)")
    s.add_argument("--cpu-layout", choices=("auto", "off"), default=None,
                   help="auto: recording a realtime run on 2-3 CPUs, simulator and controller share one CPU, planner "
                        "and recorder the others (docs/ros.md); off: the OS places them (default: the scenario's, "
                        "else auto)")


def parameter_overrides(items: list[str] | None) -> dict[str, dict[str, Any]]:
    """{node: {parameter: value}} of the ``--set NODE.PARAM=VALUE`` items (values read as YAML)."""
    import yaml

    overrides: dict[str, dict[str, Any]] = {}
    for item in items or []:
        key, _, value = item.partition("=")
        node, _, pname = key.partition(".")
        if not pname or not value:
            raise SystemExit(f"pkm launch: --set {item!r}: expected NODE.PARAM=VALUE, e.g. controller.rotary.p=100")
        overrides.setdefault(node, {})[pname] = yaml.safe_load(value)
    return overrides


def run(args: argparse.Namespace) -> int:
    from ..launch import launch

    r = launch(args.scenario, record=args.record, until=args.until, overrides=parameter_overrides(args.set),
               domain_id=args.domain_id, log_dir=args.log_dir, exit_when_finished=not args.keep_running,
               namespace=namespace_of(args), respawn=None if args.respawn is None else (args.respawn or ["all"]),
               respawn_delay=args.respawn_delay, cpu_layout=args.cpu_layout, planner=not args.no_planner,
               start_paused=args.start_paused)
    word = "failed" if r.failed else "finished" if r.finished else "stopped"
    print(f"pkm launch: {word} at t = {r.sim_time:.6f} s after {r.steps} steps "
          f"({r.wall_time:.1f} s wall{'; ' + r.message if r.message else ''})", file=sys.stderr)
    if r.bag:
        print(f"pkm launch: bag {r.bag}: {sum(r.counts.values())} messages", file=sys.stderr)
    if r.foreign:
        print(f"pkm launch: not recorded: {r.foreign}", file=sys.stderr)
    bad = {n: c for n, c in r.returncodes.items() if c not in (0, None, -2, 130)}
    if bad:
        print(f"pkm launch: node exit codes {bad}", file=sys.stderr)
    return 0 if (r.finished or r.interrupted) and not bad and not r.failed else 1
