"""The simulator node's parameters as data: :data:`SIMULATOR_PARAMETERS`, the defaults of
config/simulator.yaml, each with its unit and valid range (declared by
:func:`pkm_ros.parameters.declare_parameters`; listed in docs/ros.md by ``pkm_tools.ros_doc``), and the
simulator core they describe (:func:`simulator_from_parameters`).
"""
from __future__ import annotations

from typing import Any, Mapping

from pkm_ros.param_spec import REALTIME_PRIORITY, ParamSpec
from pkm_sim import kinematics as kin
from pkm_sim.disturbance import startup_disturbance_error
from pkm_sim.integrators import INTEGRATORS
from pkm_sim.robot import PAPER_START, load_robot
from pkm_sim.sim_time import period_ns
from pkm_sim.simulator import Simulator

__all__ = ["SIMULATOR_PARAMETERS", "MAX_EFFORT_AGE_PERIODS", "TF_DECIMATION", "simulator_from_parameters"]

#: Realtime: default ``effort_max_age``, the control periods by which the state that efforts answer
#: may lag the simulation (later answers are ignored, older held efforts zeroed: :class:`pkm_sim.lockstep.RealtimeAnswers`).
MAX_EFFORT_AGE_PERIODS = 3
#: Default ``tf_decimation``: /tf every 5 control periods (1 kHz of sim time at the 0.2 ms period).
TF_DECIMATION = 5
#: Parameters of the simulator node (defaults = config/simulator.yaml).
SIMULATOR_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("robot", "3prrr", "robot description: a bundled name (config/robots/<name>.yaml) or a YAML path",
              names_file=True),
    ParamSpec("integrator", INTEGRATORS[0], "integrator of the DAE (pkm_sim.INTEGRATORS)", choices=tuple(INTEGRATORS)),
    ParamSpec("substeps", 1, "integrator steps per control period (1)", lo=1, hi=10000),
    ParamSpec("backend", "fast", "fast: the compiled kernels of pkm_sim.compiled; numpy: the readable reference "
              "(pkm_sim.Simulator backend)", choices=("fast", "numpy")),
    ParamSpec("control_period", 0.0002, "s, control period = one simulator step (default 0.2 ms: the Table 3 "
              "gains are unstable sampled at 1 kHz); a whole number of ns", lo=1e-6, hi=0.1),
    ParamSpec("mode", "lockstep", "lockstep: step when the efforts answering the current state arrive "
              "(deterministic); realtime: step on a wall-clock schedule", choices=("lockstep", "realtime")),
    ParamSpec("realtime_factor", 1.0, "realtime mode: sim seconds per wall second (1 = real time)", lo=1e-3, hi=100.0),
    REALTIME_PRIORITY,
    ParamSpec("initial_pose", list(PAPER_START), "[x m, y m, alpha rad]: start pose (at rest); "
              "default the paper path's start", length=3),
    ParamSpec("initial_zeta", [0.0, 0.0, 0.0], "m, start slider positions from mid-stroke (locked chains 0)", length=3),
    ParamSpec("branches", [1, 1, 1], "IK working mode per chain (+1/-1, sign of the root of eq. 4)", lo=-1, hi=1,
              length=3),
    ParamSpec("margin_measure", "det", "type-II margin: det = |det A|/(l3^3 h), sigma = sigma_min of normalised A "
              "(unit-free)", choices=("det", "sigma")),
    ParamSpec("type2_threshold", kin.TYPE2_THRESHOLD, "unit-free type-II margin below which the state is "
              "classified near_type_2", lo=0.0, hi=10.0, dynamic=True),
    ParamSpec("type1_threshold", kin.TYPE1_THRESHOLD, "unit-free type-I indicator below which the state is "
              "classified near_type_1", lo=0.0, hi=1.0, dynamic=True),
    ParamSpec("state_decimation", 1, "publish pose and kinematic state every N control periods (1 = every one)",
              lo=1, hi=1000000, dynamic=True),
    ParamSpec("marker_rate", 30.0, "Hz of sim time, MarkerArray rate (0 = off)", lo=0.0, hi=1000.0, dynamic=True),
    ParamSpec("tf_decimation", TF_DECIMATION, "publish /tf (carriage_i, link2_i, link3_i, platform in frame_id) "
              "every N control periods (0 = no /tf)", lo=0, hi=1000000, dynamic=True),
    ParamSpec("frame_id", "world", "frame of the base (pose, markers, parent of the /tf and /tf_static frames)"),
    ParamSpec("effort_timeout", 0.5, "s of wall time without efforts before the node warns (lockstep) or "
              "applies zero efforts (realtime)", lo=1e-3, hi=3600.0, dynamic=True),
    ParamSpec("effort_max_age", MAX_EFFORT_AGE_PERIODS, "realtime: efforts answering a state more than this many control periods "
              "old are stale: a late answer is ignored and held efforts give way to zero efforts", lo=1, hi=100000,
              dynamic=True),
    ParamSpec("lockstep_timeout_action", "wait", "lockstep, after effort_timeout: wait (re-publish the state "
              "and keep waiting) or hold (step with the last efforts once per watchdog check: every "
              "effort_timeout / 5 s, 0.02 to 0.1 s)", choices=("wait", "hold"), dynamic=True),
    ParamSpec("wait_for_subscribers", True, "publish the first state (and start the clock) only once a controller "
              "and a planner are connected: no message lost at start-up"),
    ParamSpec("wait_for_planner", True, "with wait_for_subscribers, wait for a planner too (false: a controller "
              "that follows trajectories of its own, pkm launch --no-planner)"),
    ParamSpec("start_paused", False, "start paused (resume with pkm/set_simulation_state)"),
    ParamSpec("end_time", 0.0, "s of sim time at which the simulation stops (0 = never)", lo=0.0, hi=1e9, dynamic=True),
    ParamSpec("qos_depth", 100, "keep-last depth of the published topics (a recorder may lag this many messages)",
              lo=1, hi=100000),
    ParamSpec("max_force", 1000.0, "N, largest |(Fx, Fy)| a disturbance request may ask for", lo=0.0, hi=1e6,
              dynamic=True),
    ParamSpec("max_torque", 100.0, "N m, largest |Mz| a disturbance request may ask for", lo=0.0, hi=1e6,
              dynamic=True),
    ParamSpec("disturbance.wrench", [0.0, 0.0, 0.0], "[Fx N, Fy N, Mz N m] scheduled at start-up and after "
              "every reset (zero: none)", length=3),
    ParamSpec("disturbance.start_time", 0.0, "s of sim time at which the scheduled disturbance starts", lo=0.0,
              hi=1e9),
    ParamSpec("disturbance.duration", -1.0, "s at full value (< 0: until cleared; 0 is refused, as in "
              "pkm/inject_disturbance)", lo=-1.0, hi=1e9),
    ParamSpec("disturbance.ramp", 0.0, "s, linear ramp in and out (0: a step)", lo=0.0, hi=100.0),
)


def simulator_from_parameters(p: Mapping[str, Any]) -> Simulator:
    """The simulator core of the parameters ``p`` (name -> value; step = ``control_period`` in whole ns).

    ValueError naming the parameter for refused ``disturbance.*`` values (checked first: they are
    scheduled at start-up and after every reset) or a ``control_period`` that is no whole number of ns.
    """
    why = startup_disturbance_error(p)
    if why:
        raise ValueError(why)
    robot = load_robot(p["robot"])
    dt_ns = period_ns("control_period", p["control_period"])
    return Simulator(robot, dt=dt_ns * 1e-9, integrator=p["integrator"], substeps=p["substeps"],
                     margin_measure=p["margin_measure"], backend=p["backend"])
