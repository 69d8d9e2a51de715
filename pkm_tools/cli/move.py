"""``pkm move X Y ALPHA``: one goal of the planner's ``pkm/move_to`` action, its feedback as a
progress bar (with the type-II margin and the error), its result.

Exit status: 0 when the goal succeeded, 1 when it ended otherwise (aborted: preempted, did not
settle, the simulation reset ...), 2 when the planner rejected it (the reason, from the
planner's ``/diagnostics``, on one line) or the arguments are bad, 130 after Ctrl-C, which
cancels the goal first (the platform is brought to rest and held) and waits for that.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from typing import Any, Sequence

from .arguments import finite, ranged, yaml_float
from .ros_session import namespace_of

__all__ = ["add_parser", "run", "move"]

#: s the command waits for the action server, for the answer to a goal, for a rejection's reason
SERVER_WAIT = 10.0
REASON_WAIT = 2.0


def add_parser(sub: Any) -> None:
    s = sub.add_parser("move", help="send the planner a goal (pkm/move_to) and follow it: exit 0 reached, 1 aborted, "
                                    "2 rejected; Ctrl-C cancels it")
    s.add_argument("x", type=finite, help="m")
    s.add_argument("y", type=finite, help="m")
    s.add_argument("alpha", type=finite, help="rad")
    s.add_argument("--duration", type=ranged(yaml_float, 0.0, 1e6, open_lo=True, what="s"), default=None,
                   help="s of the move (default: from the planner's goal.* velocity and acceleration limits)")
    s.add_argument("--strategy", default="", help="redundancy strategy of this goal (default: the planner's)")
    s.add_argument("--zeta", nargs=3, type=finite, metavar="Z", help="m, strategy fixed: slider positions to move to")
    s.add_argument("--allow-singular", action="store_true",
                   help="accept a plan that crosses a type-II singularity (sliders that do not move)")


def run(args: argparse.Namespace) -> int:
    return move(args.x, args.y, args.alpha, duration=args.duration, strategy=args.strategy, zeta=args.zeta or (),
                allow_singular=args.allow_singular, namespace=namespace_of(args), domain_id=args.domain_id)


def _bar(fraction: float, width: int = 24) -> str:
    n = int(round(max(0.0, min(1.0, fraction)) * width))
    return "[" + "#" * n + "-" * (width - n) + "]"


def _progress_line(p: Any) -> str:
    margin = f"margin {p.type2_margin:.3f}" if p.measured_pose else "margin  -  "
    err = f"error {p.position_error * 1e3:6.2f} mm {math.degrees(p.orientation_error):6.2f} deg" if p.measured_pose \
        else "error   -"
    phase = ("moving", "settling", "stopping")[p.phase] if p.phase < 3 else str(p.phase)
    return (f"{_bar(p.progress)} {100.0 * p.progress:5.1f} %  t = {p.header.stamp.sec + p.header.stamp.nanosec * 1e-9:.3f} s"
            f"  {margin}  {err}  {phase}")


def move(x: float, y: float, alpha: float, *, duration: float | None = None, strategy: str = "",
         zeta: Sequence[float] = (), allow_singular: bool = False, namespace: str = "", domain_id: int | None = None,
         out: Any = None) -> int:
    """Send the goal (x m, y m, alpha rad) and follow it (module docstring); the exit status."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rclpy.action import ActionClient

    from pkm_msgs.action import MoveTo
    from pkm_ros.interfaces import ACTIONS, TOPICS, status_qos
    from pkm_ros.names import resolve_name, resolve_topic

    out = out or sys.stdout
    tty = hasattr(out, "isatty") and out.isatty()
    label = f"pkm_move_{os.getpid()}_{time.monotonic_ns() % 10**6}"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("pkm_move", context=ctx, start_parameter_services=False)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    reasons: list[str] = []

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if any(kv.key == "goal" and kv.value == label for kv in st.values) and "rejected" in st.message:
                reasons.append(st.message)

    node.create_subscription(DiagnosticArray, resolve_topic(TOPICS["diagnostics"], namespace), on_diag, status_qos())
    name = resolve_name(ACTIONS["move_to"], namespace)
    client = ActionClient(node, MoveTo, name)

    def spin_until(done: Any, timeout: float) -> bool:
        t0 = time.monotonic()
        while not done():
            if time.monotonic() - t0 > timeout:
                return False
            ex.spin_once(timeout_sec=0.05)
        return True

    try:
        if not spin_until(client.server_is_ready, SERVER_WAIT):
            print(f"pkm move: action {name} not available within {SERVER_WAIT:g} s (is the planner running in this "
                  "domain and namespace?)", file=sys.stderr)
            return 1
        goal = MoveTo.Goal()
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(alpha / 2.0), math.cos(alpha / 2.0)
        goal.poses = [pose]
        goal.durations = [float(duration)] if duration else []
        goal.strategy, goal.zeta, goal.allow_singular, goal.label = strategy, [float(z) for z in zeta], \
            bool(allow_singular), label
        last = {"line": "", "shown": -1.0}

        def on_feedback(msg: Any) -> None:
            p = msg.feedback.progress
            line = _progress_line(p)
            if tty:
                print("\r" + line, end="", file=out, flush=True)
            elif p.progress - last["shown"] >= 0.1 or p.phase != 0 and last["line"][-8:] != line[-8:]:
                print(line, file=out, flush=True)
                last["shown"] = p.progress
            last["line"] = line

        print(f"pkm move: goal (x = {x:g} m, y = {y:g} m, alpha = {alpha:g} rad)", file=out, flush=True)
        sent = client.send_goal_async(goal, feedback_callback=on_feedback)
        interrupted = False
        try:
            answered = spin_until(sent.done, SERVER_WAIT)
        except KeyboardInterrupt:  # Ctrl-C before the answer: wait for it, to cancel an accepted goal
            interrupted = True
            answered = spin_until(sent.done, SERVER_WAIT)
        if not answered:
            print(f"pkm move: no answer from {name} within {SERVER_WAIT:g} s", file=sys.stderr)
            return 130 if interrupted else 1
        handle = sent.result()
        if not handle.accepted:
            spin_until(lambda: bool(reasons), REASON_WAIT)
            why = reasons[0].split(" rejected: ", 1)[-1] if reasons else "the planner's log and /diagnostics say why"
            print(f"pkm move: rejected: {why}", file=sys.stderr)
            return 130 if interrupted else 2
        result = handle.get_result_async()
        if not interrupted:
            try:
                spin_until(result.done, math.inf)
            except KeyboardInterrupt:
                interrupted = True
        if interrupted and not result.done():  # Ctrl-C: cancel (the platform comes to rest), then report
            print(("\n" if tty else "") + "pkm move: canceling (Ctrl-C)", file=out, flush=True)
            handle.cancel_goal_async()
            spin_until(result.done, 30.0)
        if tty and last["line"]:
            print(file=out)
        if not result.done():
            print("pkm move: no result", file=sys.stderr)
            return 130 if interrupted else 1
        r = result.result().result
        end = ""
        if len(r.final_pose):
            end = (f"; final pose ({r.final_pose[0]:.4f} m, {r.final_pose[1]:.4f} m, {r.final_pose[2]:.4f} rad), error "
                   f"{r.position_error * 1e3:.3f} mm, {math.degrees(r.orientation_error):.3f} deg, min margin "
                   f"{r.min_type2_margin:.3f}, {r.duration:.3f} s of sim time")
        word = "succeeded" if r.success else "aborted" if not interrupted else "canceled"
        print(f"pkm move: {word}: {r.message}{end}", file=out, flush=True)
        if interrupted:
            return 130
        return 0 if r.success else 1
    finally:
        client.destroy()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
