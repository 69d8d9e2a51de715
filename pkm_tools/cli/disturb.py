"""``pkm disturb``: inject a wrench on the end effector (``pkm/inject_disturbance``) or clear one
(``pkm/clear_disturbance``); the fields are checked by the simulator's own rules first."""
from __future__ import annotations

import argparse
from typing import Any

from .arguments import checked, finite
from .ros_session import call_service, namespace_of, ros_context

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    from pkm_sim.service_limits import check_disturbance_id

    s = sub.add_parser("disturb", help="inject (or clear) a disturbance wrench on the end effector")
    s.add_argument("--fx", type=finite, default=0.0, help="N")
    s.add_argument("--fy", type=finite, default=0.0, help="N")
    s.add_argument("--mz", type=finite, default=0.0, help="N m")
    s.add_argument("--fz", type=finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--mx", type=finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--my", type=finite, default=0.0, help=argparse.SUPPRESS)
    s.add_argument("--start", type=finite, default=0.0,
                   help="s of sim time, <= 1e9 (default 0: now; a window that would end before now is refused)")
    s.add_argument("--duration", type=finite, default=-1.0,
                   help="s at full value, > 0 (default, or < 0: until cleared; 0 is refused)")
    s.add_argument("--ramp", type=finite, default=0.0, help="s of linear ramp in and out, 0-100 (default 0)")
    s.add_argument("--clear", action="store_true", help="clear disturbances instead")
    s.add_argument("--id", type=checked(int, check_disturbance_id), default=0,
                   help="with --clear: the id to clear (default 0 = all)")


def run(args: argparse.Namespace) -> int:
    from pkm_msgs.srv import ClearDisturbance, InjectDisturbance
    from pkm_ros.interfaces import SERVICES
    from pkm_ros.names import resolve_name
    from pkm_sim.service_limits import check_disturbance, check_disturbance_id

    why = (check_disturbance_id(args.id) if args.clear else
           check_disturbance((args.fx, args.fy, args.fz), (args.mx, args.my, args.mz), args.start, args.duration, args.ramp))
    if why:  # refused before anything is sent (the simulator checks the same, and max_force / max_torque)
        raise ValueError(f"disturb: {why}")
    ns = namespace_of(args)
    with ros_context(args.domain_id) as ctx:
        if args.clear:
            r = call_service(ctx, ClearDisturbance, resolve_name(SERVICES["clear_disturbance"], ns),
                             ClearDisturbance.Request(id=args.id))
            print(f"success: {r.success}\nmessage: {r.message}\ncleared: {r.cleared}")
            return 0 if r.success else 1
        req = InjectDisturbance.Request()
        req.wrench.force.x, req.wrench.force.y, req.wrench.torque.z = args.fx, args.fy, args.mz
        req.wrench.force.z, req.wrench.torque.x, req.wrench.torque.y = args.fz, args.mx, args.my
        req.start_time, req.duration, req.ramp = args.start, args.duration, args.ramp
        r = call_service(ctx, InjectDisturbance, resolve_name(SERVICES["inject_disturbance"], ns), req)
    print(f"success: {r.success}\nmessage: {r.message}\nid: {r.id}")
    return 0 if r.success else 1
