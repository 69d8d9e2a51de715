"""Helpers of the ROS tests: the node set in one executor, a probe node, the ROS-free loop."""
from __future__ import annotations

import functools
import math
import subprocess
import sys
import time

import numpy as np

import rclpy
from rclpy.parameter import Parameter

from sensor_msgs.msg import JointState

from pkm_control.controller import Controller, load_controller_config
from pkm_control.ros.node import ControllerNode
from pkm_msgs.msg import ActuatorSetpoints, ControllerState, KinematicState
from pkm_planner.ros.node import PlannerNode
from pkm_planner.setpoints import GridSetpoints, Planner, load_planner_params
from pkm_sim import Simulator
from pkm_sim.robot import robots_dir
from pkm_ros.interfaces import TOPICS, control_qos
from pkm_ros.stamps import stamp_ns
from pkm_sim.ros.node import SimulatorNode

CONFIG = robots_dir().parent
DT = 2e-4
DT_NS = 200_000


class Probe:
    """A node recording what the node set publishes (stamps and payloads)."""

    def __init__(self, ctx):
        self.node = rclpy.create_node("probe", context=ctx, start_parameter_services=False)
        self.joints: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.joint_list: list[tuple[int, np.ndarray]] = []  # in arrival order (a reset repeats stamps)
        self.efforts: dict[int, np.ndarray] = {}
        self.setpoints: dict[int, np.ndarray] = {}
        self.ctl: dict[int, ControllerState] = {}
        self.kin: list[KinematicState] = []
        self.counts = {"joints": 0, "efforts": 0, "setpoints": 0}
        qos = control_qos(1000)
        self.node.create_subscription(JointState, TOPICS["joint_states"], self._j, qos)
        self.node.create_subscription(JointState, TOPICS["efforts"], self._e, qos)
        self.node.create_subscription(ActuatorSetpoints, TOPICS["setpoints"], self._s, qos)
        self.node.create_subscription(ControllerState, TOPICS["controller_state"], self._c, qos)
        self.node.create_subscription(KinematicState, TOPICS["kinematic_state"], self.kin.append, qos)

    def _j(self, m):
        self.counts["joints"] += 1
        self.joints[stamp_ns(m.header.stamp)] = (np.array(m.position), np.array(m.velocity), np.array(m.effort))
        self.joint_list.append((stamp_ns(m.header.stamp), np.array(m.position)))

    def _e(self, m):
        self.counts["efforts"] += 1
        self.efforts[stamp_ns(m.header.stamp)] = np.array(m.effort)

    def _s(self, m):
        self.counts["setpoints"] += 1
        self.setpoints[stamp_ns(m.header.stamp)] = np.array(m.position)

    def _c(self, m):
        self.ctl[stamp_ns(m.header.stamp)] = m


class NodeSet:
    """Simulator, planner, controller (and a probe) in one SingleThreadedExecutor."""

    def __init__(self, ctx, sim=(), planner=(), controller=()):
        self.ctx = ctx
        self.sim = SimulatorNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in sim])
        self.planner = PlannerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in planner])
        self.controller = ControllerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in controller])
        self.probe = Probe(ctx)
        self.client = rclpy.create_node("client", context=ctx, start_parameter_services=False)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        for n in (self.sim, self.planner, self.controller, self.probe.node, self.client):
            self.ex.add_node(n)

    def spin_until(self, cond, timeout=60.0):
        t0 = time.monotonic()
        while not cond():
            assert time.monotonic() - t0 < timeout, "timed out"
            self.ex.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.01)

    def call(self, srv_type, name, req, node_name=None):
        cli = self.client.create_client(srv_type, name)
        self.spin_until(cli.service_is_ready, 10.0)
        fut = cli.call_async(req)
        self.spin_until(fut.done, 10.0)
        self.client.destroy_client(cli)
        return fut.result()

    def set_params(self, node, **values):
        return node.set_parameters([Parameter(k, value=v) for k, v in values.items()])

    def close(self):
        self.ex.shutdown()
        for n in (self.sim, self.planner, self.controller, self.probe.node, self.client):
            n.destroy_node()


@functools.lru_cache(maxsize=16)
def _core_run(n_steps: int, schedule: tuple, strategy: str, robot: str, zeta0: tuple):
    pp = load_planner_params(CONFIG / "planner.yaml")
    pp.update(robot=robot, strategy=strategy)
    planner = Planner.from_params(pp)
    cfg, _ = load_controller_config(CONFIG / "controller.yaml")
    ctl = Controller(robot, cfg)
    sim = Simulator(robot, dt=DT)
    s = sim.reset([0.150, 0.0, math.radians(25.0)], zeta0, (1, 1, 1))
    q = {0: s.q.copy()}
    grid = GridSetpoints(planner, DT_NS)  # the planner node's batches (same floats)
    for k in range(n_steps):
        sp = grid.get(k)
        e = ctl.step_setpoint(sp, s.actuator_position, s.actuator_velocity)
        w = next((wr for k0, k1, wr in schedule if k0 <= k < k1), (0.0, 0.0, 0.0))
        s = sim.step(e, w)
        q[(k + 1) * DT_NS] = s.q.copy()
    return q


def core_run(n_steps: int, schedule: tuple = (), strategy: str = "gradient", robot: str = "3prrr",
             zeta0: tuple = (0.0, 0.0, 0.0)) -> dict[int, np.ndarray]:
    """The ROS-free loop in lockstep order with the nodes' default parameters (config/*.yaml).

    ``schedule``: ((k_from, k_to, (Fx, Fy, Mz)), ...) the wrench held over periods k_from..k_to-1.
    Returns stamp (ns) -> q (12,) after each period (cached: several tests share runs).
    """
    return _core_run(int(n_steps), tuple(schedule), strategy, robot, tuple(float(z) for z in zeta0))


def bag_plain(v):
    """A message read from a bag as nested lists and dicts of Python numbers and strings."""
    import dataclasses

    if dataclasses.is_dataclass(v):
        return {f.name: bag_plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [bag_plain(x) for x in v]
    return v


#: the pkm command of this venv (python -m pkm_tools.cli)
PKM = [sys.executable, "-m", "pkm_tools.cli"]


def run_pkm(ros_processes, args, timeout=120.0, check=True) -> tuple[int, str]:
    """``pkm ARGS`` as a process of the test's domain: (exit code, stdout and stderr); ``check``:
    it must exit 0."""
    p = ros_processes.start(PKM + list(args))
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        ros_processes.stop(p)
        out, _ = p.communicate()
        raise AssertionError(f"pkm {' '.join(args)} timed out:\n{out.decode(errors='replace')[-3000:]}") from None
    text = out.decode(errors="replace")
    if check:
        assert p.returncode == 0, f"pkm {' '.join(args)} exited {p.returncode}:\n{text[-3000:]}"
    return p.returncode, text
