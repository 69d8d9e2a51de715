"""The cost of a goal: from a pkm/move_to goal to the first setpoint of its plan, per strategy, and
the planner's CPU per control period while it follows a goal (against holding, without one).

    python bench/bench_goals.py                 # 3 goals per strategy (gradient, fixed, optimized)
    python bench/bench_goals.py --goals 5

One node set of the ``goals_3prrr`` scenario (lockstep, ``pkm launch`` in this process); a client
node here sends goals between two poses 0.1 m apart, one at a time from rest, each with its
strategy, and subscribes to ``pkm/setpoints`` (one reader more for the planner).

* goal to first setpoint: wall time from sending the goal to the arrival here of the first
  setpoint stamped with the move's start (the result's ``start_time``: the planner publishes the
  new plan from there, at once; for ``optimized`` once its profile is computed, which is most of it);
* planner CPU per period: the planner process's CPU time (/proc, utime + stime) over the control
  periods the simulator took (pkm/get_simulation_state) from the goal's acceptance to its result,
  and over as long a stretch of holding just before it.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
sys.path.insert(0, str(HERE))

POSES = ((0.10, 0.00, 0.45), (0.03, 0.06, 0.55))  # m, m, rad: reachable, 0.1 m apart
STRATEGIES = ("gradient", "fixed", "optimized")


def _cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--goals", type=int, default=3, help="goals per strategy (default 3)")
    ap.add_argument("--domain-id", type=int, default=None)
    a = ap.parse_args(argv)

    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.action import ActionClient

    from pkm_msgs.action import MoveTo
    from pkm_msgs.msg import ActuatorSetpoints
    from pkm_msgs.srv import GetSimulationState
    from pkm_ros.interfaces import ACTIONS, SERVICES, TOPICS, control_qos
    from pkm_ros.stamps import stamp_ns
    from pkm_tools.launch import LaunchResult, launch

    from bench_sim import machine

    domain = a.domain_id if a.domain_id is not None else 150 + os.getpid() % 60
    status, stop, pids = LaunchResult(), threading.Event(), {}
    th = threading.Thread(target=launch, args=("goals_3prrr",), daemon=True,
                          kwargs=dict(domain_id=domain, echo=False, stop_event=stop, status=status,
                                      exit_when_finished=False, on_started=lambda p: pids.update(
                                          {n: q.pid for n, q in p.procs.items()})))
    th.start()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bench_goals", context=ctx, start_parameter_services=False)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    arrivals: dict[int, float] = {}

    def on_setpoint(m: ActuatorSetpoints) -> None:  # (taken at once: the node is spun without pause)
        arrivals.setdefault(stamp_ns(m.header.stamp), time.monotonic())

    node.create_subscription(ActuatorSetpoints, TOPICS["setpoints"], on_setpoint, control_qos(1000))
    client = ActionClient(node, MoveTo, ACTIONS["move_to"])
    state = node.create_client(GetSimulationState, SERVICES["get_simulation_state"])

    def spin_until(cond, timeout=120.0, what="") -> None:
        t0 = time.monotonic()
        while not cond():
            if time.monotonic() - t0 > timeout:
                raise RuntimeError(f"bench_goals: timed out after {timeout:g} s waiting for {what}")
            ex.spin_once(timeout_sec=0.002)

    def steps() -> int:
        f = state.call_async(GetSimulationState.Request())
        spin_until(f.done, 10.0, what="pkm/get_simulation_state")
        return int(f.result().step)

    rows: dict[str, list[tuple[float, float, float]]] = {s: [] for s in STRATEGIES}
    try:
        spin_until(lambda: client.server_is_ready() and state.service_is_ready() and status.steps > 100, 120.0,
                   what="the action server, the state service and 100 steps")
        k0, c0 = steps(), _cpu_s(pids["planner"])  # before the first goal: no joint_states reader in the planner
        t_idle = time.monotonic() + 2.0
        spin_until(lambda: time.monotonic() >= t_idle)
        first_idle = 1e6 * (_cpu_s(pids["planner"]) - c0) / max(1, steps() - k0)
        n = 0
        for _ in range(a.goals):
            for strategy in STRATEGIES:
                x, y, al = POSES[n % 2]
                n += 1
                k0, c0 = steps(), _cpu_s(pids["planner"])
                t_idle = time.monotonic() + 0.5  # holding: the planner's cost without a goal (spun: no backlog here)
                spin_until(lambda t_idle=t_idle: time.monotonic() >= t_idle)
                k1, c1 = steps(), _cpu_s(pids["planner"])
                goal = MoveTo.Goal(label=f"bench_{strategy}_{n}", strategy=strategy)
                p = PoseStamped()
                p.pose.position.x, p.pose.position.y = x, y
                p.pose.orientation.z, p.pose.orientation.w = math.sin(al / 2.0), math.cos(al / 2.0)
                goal.poses = [p]
                sent_at = time.monotonic()
                f = client.send_goal_async(goal)
                spin_until(f.done, what=f"the answer to goal {goal.label}")
                if not f.result().accepted:
                    raise RuntimeError(f"bench_goals: goal {goal.label} rejected")
                r = f.result().get_result_async()
                spin_until(r.done, what=f"the result of goal {goal.label}")
                k2, c2 = steps(), _cpu_s(pids["planner"])
                res = r.result().result
                if not res.success:  # (its start and CPU would not be a goal's cost)
                    raise RuntimeError(f"bench_goals: goal {goal.label} ended {res.message!r}")
                t_s = stamp_ns(res.start_time)
                spin_until(lambda t_s=t_s: t_s in arrivals, 10.0, what="the first setpoint of the move")
                idle = 1e6 * (c1 - c0) / max(1, k1 - k0)
                busy = 1e6 * (c2 - c1) / max(1, k2 - k1)
                rows[strategy].append((1e3 * (arrivals[t_s] - sent_at), busy, idle))
    finally:
        stop.set()
        client.destroy()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        th.join(timeout=60.0)
    m = machine()
    print(f"{m['date']}; {m['cpu']}, {m['cores']} cores (load average {m['load']} at start); goals_3prrr, lockstep, "
          f"{a.goals} goals per strategy, from rest, 0.1 m each")
    print("\n| strategy | goal to first setpoint, ms (median, max) | planner CPU us / period, following a goal "
          "(median) | holding, no goal (median) |\n|---|---|---|---|")
    for s, rr in rows.items():
        lat, busy, idle = zip(*rr)
        print(f"| {s} | {statistics.median(lat):.1f}, {max(lat):.1f} | {statistics.median(busy):.0f} | "
              f"{statistics.median(idle):.0f} |")
    print(f"\nHolding before the first goal (the planner reads joint_states from the first goal on): "
          f"{first_idle:.0f} us / period.  Holding is measured after the goal before it (its strategy's hold).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
