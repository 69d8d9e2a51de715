"""One experiment run through the ROS 2 node set: simulator, planner and controller as
processes (``pkm_tools.launch``, the same as ``pkm launch``) in lockstep over DDS, every
topic recorded into a rosbag2 MCAP bag (``pkm_tools.bag.Recorder``), and the run's
time series read back from that bag.

The nodes get their defaults from ``config/{simulator,planner,controller}.yaml`` and a
scenario file written for the run (``<bag>.scenario.yaml`` beside the bag) with what
:mod:`.runs` gives the cores in ``--no-ros`` mode: robot, control period, strategy and
fixed zeta, feed-forward, the start pose and slider positions of the plan, the end time
and the disturbance (scheduled by the simulator node's ``disturbance.*`` parameters,
applied from its start time, in integer nanoseconds).  So both modes run the same cores
with the same inputs in the same order; the summary test checks that they agree.
"""
from __future__ import annotations

import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pkm_sim.robot import load_robot

from .record import RunRecord
from .runs import make_planner, planner_notes
from .spec import RunSpec

__all__ = ["run_ros", "scenario_for", "record_from_bag", "DEFAULT_DOMAIN_ID"]

#: ROS_DOMAIN_ID of the experiment's node sets unless given (away from the default 0, so a
#: node set a user runs on the default domain does not hear the experiment, nor it them).
DEFAULT_DOMAIN_ID = 57


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def scenario_for(spec: RunSpec) -> dict[str, Any]:
    """The scenario (ROS 2 parameter file content) of one run."""
    robot = load_robot(spec.configuration)
    planner = make_planner(spec, robot)
    sp0 = planner.setpoint(planner.path.start_time)
    dist_d = -1.0 if spec.disturbance_duration is None else float(spec.disturbance_duration)
    sim: dict[str, Any] = {
        "mode": "lockstep",
        "initial_pose": [float(v) for v in sp0.pose],
        "initial_zeta": [float(v) for v in sp0.zeta],
        "branches": [int(b) for b in planner.branches],
        "end_time": float(spec.duration),
        "disturbance": {"wrench": [float(w) for w in spec.disturbance_wrench],
                        "start_time": float(spec.disturbance_start), "duration": dist_d, "ramp": 0.0},
    }
    if spec.integrator is not None:
        sim["integrator"] = spec.integrator
    return {
        "/**": {"ros__parameters": {"robot": spec.configuration, "control_period": float(spec.control_period)}},
        "/**/simulator": {"ros__parameters": sim},
        "/**/planner": {"ros__parameters": {"strategy": spec.planner, "branches": [int(b) for b in planner.branches],
                                        "fixed": {"zeta": [float(z) for z in spec.fixed_zeta]}}},
        "/**/controller": {"ros__parameters": {"feedforward": bool(spec.feedforward)}},
    }, planner


def run_ros(spec: RunSpec, *, bag_root: str | os.PathLike | None = "results/bags", domain_id: int | None = None,
            progress=_stderr, timeout: float | None = None) -> RunRecord:
    """Run ``spec`` through the node set (processes, lockstep), record the bag, read it back."""
    from pkm_tools.launch import launch

    t_wall = time.perf_counter()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    root = Path(bag_root if bag_root is not None else "results/bags")
    root.mkdir(parents=True, exist_ok=True)
    bag = root / spec.name
    if bag.exists():
        shutil.rmtree(bag)  # rosbag2 writers need a new folder; this is the experiment's own output
    scen, planner = scenario_for(spec)
    scen_path = root / f"{spec.name}.scenario.yaml"
    scen_path.write_text(f"# scenario of experiment run {spec.name} (written by pkm_tools.experiment)\n"
                         + yaml.safe_dump(scen, sort_keys=False, default_flow_style=None))
    if timeout is None:
        timeout = 120.0 + 200.0 * spec.duration  # wall s: a stuck run is stopped, not waited for
    res = launch(scen_path, record=bag, until=spec.duration, domain_id=DEFAULT_DOMAIN_ID if domain_id is None else domain_id,
                 log_dir=root / f"{spec.name}.logs", echo=False, timeout=timeout,
                 progress=(lambda m: progress(f"  {spec.name} [ros] {m}")) if progress else (lambda m: None))
    rec = record_from_bag(bag, spec, planner)
    rec.wall_time_s = time.perf_counter() - t_wall
    if not res.finished:
        rec.completed = False
        rec.error = rec.error or f"the node set did not finish: {res.message or 'stopped'} (t = {res.sim_time:.6f} s)"
    elif res.message and "stopped at" in res.message and "end_time" not in res.message:
        rec.completed = False
        rec.error = res.message
    rec.info = (f"node processes exit codes {res.returncodes}; {res.steps} steps in {res.wall_time:.1f} s "
                f"({res.steps / max(res.wall_time, 1e-9):.0f} steps per wall s)")
    return rec


def _by_stamp(msgs: list[tuple[int, Any]]) -> dict[int, Any]:
    """stamp (ns) -> the first message with that header stamp (re-published ones are duplicates)."""
    out: dict[int, Any] = {}
    for _, m in msgs:
        st = m.header.stamp
        ns = int(st.sec) * 1_000_000_000 + int(st.nanosec)
        out.setdefault(ns, m)
    return out


def record_from_bag(bag: str | os.PathLike, spec: RunSpec, planner=None) -> RunRecord:
    """The run's time series from its bag (states k = 0..N, setpoints/efforts k = 0..N-1)."""
    from pkm_ros.interfaces import TOPICS
    from pkm_sim.sim_time import period_ns
    from pkm_tools.bag import read_bag

    robot = load_robot(spec.configuration)
    if planner is None:
        planner = make_planner(spec, robot)
    topics = {k: ("/" + TOPICS[k]) if not TOPICS[k].startswith("/") else TOPICS[k]
              for k in ("joint_states", "pose", "kinematic_state", "setpoints", "efforts", "controller_state",
                        "disturbance")}
    data = read_bag(bag, topics.values())
    js = _by_stamp(data.get(topics["joint_states"], []))
    po = _by_stamp(data.get(topics["pose"], []))
    ks = _by_stamp(data.get(topics["kinematic_state"], []))
    sp = _by_stamp(data.get(topics["setpoints"], []))
    ef = _by_stamp(data.get(topics["efforts"], []))
    cs = _by_stamp(data.get(topics["controller_state"], []))
    dist = sorted(_by_stamp(data.get(topics["disturbance"], [])).items())
    dt_ns = period_ns("control_period", spec.control_period)
    n = spec.n_steps
    # the states the simulator reached, in order, without a gap
    n_states = 0
    while n_states <= n and n_states * dt_ns in js and n_states * dt_ns in po and n_states * dt_ns in ks:
        n_states += 1
    nc = max(n_states - 1, 0)
    while nc > 0 and not all(k * dt_ns in sp and k * dt_ns in ef for k in range(nc)):
        nc -= 1  # (never expected: the simulator steps only on answered states)
    ns_ = nc + 1 if n_states > 0 else 0
    t = np.array([k * dt_ns * 1e-9 for k in range(ns_)])
    q = np.zeros((ns_, 12))
    qd = np.zeros((ns_, 12))
    margin = np.zeros(ns_)
    det = np.zeros(ns_)
    res = np.zeros(ns_)
    for k in range(ns_):
        j, p, m = js[k * dt_ns], po[k * dt_ns], ks[k * dt_ns]
        q[k, :9] = j.position
        qd[k, :9] = j.velocity
        o = p.pose.orientation
        q[k, 9:12] = (p.pose.position.x, p.pose.position.y, 2.0 * math.atan2(o.z, o.w))
        margin[k], det[k], res[k] = m.type2_margin, m.det_a_normalized, m.constraint_residual
    names = ("position", "velocity", "acceleration", "q", "qd", "qdd")
    arr = {nm: np.zeros((nc, 12 if nm.startswith("q") else 6)) for nm in names}
    effort = np.zeros((nc, 6))
    sat = np.zeros((nc, 6), dtype=bool)
    wrench = np.zeros((nc, 3))
    di = 0
    cur = np.zeros(3)
    for k in range(nc):
        s = sp[k * dt_ns]
        for nm in names:
            arr[nm][k] = getattr(s, nm)
        effort[k] = ef[k * dt_ns].effort
        c = cs.get(k * dt_ns)
        if c is not None:
            sat[k] = c.saturated
        while di < len(dist) and dist[di][0] <= k * dt_ns:
            w = dist[di][1].wrench
            cur = np.array([w.force.x, w.force.y, w.torque.z])
            di += 1
        wrench[k] = cur
    path = planner.path
    pose_d = np.array([path.evaluate(float(tk))[0] for tk in t]).reshape(ns_, 3)
    holding = [k for k in range(nc) if sp[k * dt_ns].status != 0]
    n_invalid = len(holding)
    first = holding[0] * dt_ns * 1e-9 if holding else None
    rec = RunRecord(
        name=spec.name, mode="ros", t=t, q=q, qd=qd, pose=q[:, 9:12].copy(), pose_desired=pose_d,
        type2_margin=margin, det_A_normalized=det, constraint_residual=res,
        setpoint_position=arr["position"], setpoint_velocity=arr["velocity"], setpoint_acceleration=arr["acceleration"],
        plan_q=arr["q"], plan_qd=arr["qd"], plan_qdd=arr["qdd"], effort=effort, wrench=wrench, saturated=sat,
        completed=nc == n, error="" if nc == n else f"the bag ends after {nc} of {n} control periods",
        bag=str(bag), notes=[], planner_params=dict(planner.strategy.params()),
    )
    rec.notes += _notes(planner, n_invalid, first, spec.control_period, t[:nc])
    return rec


def _notes(planner, n_invalid: int, first: float | None, dt: float, times: np.ndarray) -> list[str]:
    for t in times:  # replay the (deterministic) slider plan for the strategy's own counters
        planner.strategy.sample(float(t))
    return planner_notes(planner, n_invalid, first, dt)
