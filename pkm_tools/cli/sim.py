"""``pkm sim state | pause | play | stop | step N | reset``: the simulator's run-control services."""
from __future__ import annotations

import argparse
from typing import Any

from .arguments import checked, finite, ranged, yaml_float
from .ros_session import call_service, namespace_of, ros_context

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    from pkm_sim.service_limits import check_steps

    s = sub.add_parser("sim", help="simulation control: state, pause, play, stop (pause + reset), step N, reset")
    sv = s.add_subparsers(dest="verb", required=True)
    for v in ("state", "pause", "play", "stop"):
        sv.add_parser(v)
    t = sv.add_parser("reset", help="back to t = 0 at rest, at the simulator's initial pose or at X Y ALPHA")
    t.add_argument("pose", nargs="*", type=finite, metavar="X Y ALPHA", help="m, m, rad (default: initial_pose)")
    t.add_argument("--zeta", nargs=3, type=finite, metavar="Z", help="m, slider positions (default: initial_zeta)")
    t.add_argument("--branches", nargs=3, type=ranged(int, -1, 1), metavar="S",
                   help="IK working mode per chain, +1 or -1 (default: the simulator's branches)")
    t = sv.add_parser("step")
    t.add_argument("steps", type=checked(int, check_steps), help="control periods, 1-1000000000")
    t.add_argument("--wait", action="store_true", help="return once the steps were taken")
    t.add_argument("--timeout", type=ranged(yaml_float, 0.0, open_lo=True), default=60.0,
                   help="with --wait: wall s to wait for the answer")


def print_state(ctx: Any, ns: str) -> int:
    """The simulator's state, sim time, step, mode and message as YAML."""
    import yaml

    from pkm_msgs.srv import GetSimulationState
    from pkm_ros.interfaces import SERVICES
    from pkm_ros.names import resolve_name

    r = call_service(ctx, GetSimulationState, resolve_name(SERVICES["get_simulation_state"], ns),
                     GetSimulationState.Request(), repeatable=True)
    R = GetSimulationState.Response
    names = {R.STATE_STOPPED: "stopped", R.STATE_PLAYING: "playing", R.STATE_PAUSED: "paused",
             R.STATE_QUITTING: "quitting", R.STATE_FINISHED: "finished"}
    print(yaml.safe_dump({"state": names.get(r.state, r.state),
                          "sim_time": round(r.sim_time.sec + r.sim_time.nanosec * 1e-9, 9),
                          "step": int(r.step), "mode": r.mode, "message": r.message},
                         sort_keys=False, width=1000).rstrip())
    return 0


def run(args: argparse.Namespace) -> int:
    from pkm_msgs.srv import ResetSimulation, SetSimulationState, StepSimulation
    from pkm_ros.interfaces import SERVICES
    from pkm_ros.names import resolve_name

    ns = namespace_of(args)
    with ros_context(args.domain_id) as ctx:
        if args.verb == "state":
            return print_state(ctx, ns)
        if args.verb in ("pause", "play", "stop"):
            S = SetSimulationState.Request
            st = {"pause": S.STATE_PAUSED, "play": S.STATE_PLAYING, "stop": S.STATE_STOPPED}[args.verb]
            r = call_service(ctx, SetSimulationState, resolve_name(SERVICES["set_simulation_state"], ns),
                             SetSimulationState.Request(state=st), repeatable=True)
        elif args.verb == "step":
            r = call_service(ctx, StepSimulation, resolve_name(SERVICES["step_simulation"], ns),
                             StepSimulation.Request(steps=args.steps, wait_until_done=args.wait), timeout=args.timeout)
        else:
            if len(args.pose) not in (0, 3):
                raise ValueError(f"sim reset: pose {args.pose}: valid: none (the simulator's initial_pose) or X Y ALPHA "
                                 "(m, m, rad)")
            req = ResetSimulation.Request(pose=list(args.pose), zeta=list(args.zeta or []), branches=list(args.branches or []))
            r = call_service(ctx, ResetSimulation, resolve_name(SERVICES["reset_simulation"], ns), req)
    print(f"success: {r.success}\nmessage: {r.message}")
    return 0 if r.success else 1
