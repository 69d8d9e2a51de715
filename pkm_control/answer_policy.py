"""How the controller answers a state (ROS-free): which setpoint source is active, the setpoint
limited to the robot, the PID step, never a non-finite effort, and when the full state goes out.

The controller node pairs a state with its setpoint by stamp and hands the pair to
:meth:`AnswerPolicy.answer`.  Setpoints come from one source at a time (``planner``: the
planner's pkm/setpoints; ``trajectory``: a JointTrajectory sampled on the control grid by
:class:`~pkm_control.trajectory_input.TrajectoryFollower`); a message of the other source is
ignored and said once until the source changes.  Diagnostics for the adapter collect in
:attr:`AnswerPolicy.events` as (level, message, stamp ns).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from pkm_sim.robot import ACTUATOR_NAMES, JOINT_NAMES

from .controller import Controller
from .trajectory_input import TrajectoryFollower

__all__ = ["AnswerPolicy", "Answer", "ActuatorIndex", "SETPOINT_SOURCES", "SETPOINT_WARNING_PERIOD", "JOINT_OF_ACTUATOR",
           "UNNAMED_SETPOINTS"]

#: where the controller's setpoints come from (one at a time)
SETPOINT_SOURCES = ("planner", "trajectory")
#: index in the 9 joint_states joints (q order) of each actuator (eq. 8 order)
JOINT_OF_ACTUATOR = np.array([JOINT_NAMES.index(n) for n in ACTUATOR_NAMES])
#: setpoints without names: actuator order
UNNAMED_SETPOINTS = np.arange(6)
_NO_STATE = np.zeros(0)  # a sampled trajectory carries no planned full state
#: s (wall) between two warnings about limited setpoints (rclpy's throttle_duration_sec)
SETPOINT_WARNING_PERIOD = 1.0
#: pkm_msgs/ActuatorSetpoints STATUS_OK: a valid setpoint
STATUS_OK = 0


class ActuatorIndex:
    """Indices of the actuators in a message's names, by names (``unnamed`` for a message without)."""

    def __init__(self, unnamed: np.ndarray) -> None:
        self.unnamed = unnamed
        self._cache: dict[tuple[str, ...], np.ndarray | None] = {}

    def lookup(self, names: Sequence[str]) -> tuple[np.ndarray | None, bool]:
        """(indices or None if an actuator is missing, whether these names are new)."""
        key = tuple(names)
        if key in self._cache:
            return self._cache[key], False
        idx = None
        if all(n in key for n in ACTUATOR_NAMES):
            idx = np.array([key.index(n) for n in ACTUATOR_NAMES])
        elif not key:
            idx = self.unnamed
        self._cache[key] = idx
        return idx, True


@dataclass
class Answer:
    """The answer to one state: ``efforts`` (6,) N m / N (None: no effort, ``error`` says why),
    ``error`` a problem for the log, ``limited`` why the setpoint was limited ("" if not), whether
    the controller's full state goes out with it, and an error said once for unknown setpoint names."""

    efforts: np.ndarray | None
    error: str = ""
    limited: str = ""
    publish_state: bool = False
    unknown_names: str = ""


class AnswerPolicy:
    """The rules of the controller node's answers (module docstring) over ``controller``."""

    def __init__(self, controller: Controller, source: str = "planner", state_decimation: int = 1) -> None:
        self.controller = controller
        self.source = source
        self.state_decimation = int(state_decimation)
        self.follower = TrajectoryFollower()  #: the setpoints of source ``trajectory``
        self.state_index = ActuatorIndex(JOINT_OF_ACTUATOR)
        self.setpoint_index = ActuatorIndex(UNNAMED_SETPOINTS)
        self.steps = 0  #: states answered
        self.setpoints_limited = 0  #: setpoints clamped, wrapped or held (Controller.limit_setpoint)
        self.events: list[tuple[int, str, int | None]] = []
        self._limited = False  # the last setpoint was limited
        self._said: set[str] = set()  # what is being ignored, said once (until the source changes)

    def ignored(self, what: str, why: str, s: int | None) -> None:
        """Something ignored (``what``: a source not in use, the feed-forward): said once until the source changes."""
        if what not in self._said:
            self._said.add(what)
            self.events.append((1, why, s))

    def takes(self, source: str, why: str, s: int | None) -> bool:
        """Whether a message of ``source`` is used (else it is ignored, said once with ``why``)."""
        if self.source == source:
            return True
        self.ignored(source, why, s)
        return False

    def set_source(self, source: str) -> None:
        """Switch the setpoint source: from the next state, its position held until a trajectory comes."""
        if source != self.source:
            self.follower.restart()
            self._said.clear()
        self.source = source

    def restart(self, s: int) -> None:
        """Time went back to ``s`` (a reset): the PID restarts, a trajectory is followed anew."""
        self.controller.reset()
        self.follower.restart()
        self.events.append((0, f"time jumped back to {s * 1e-9:.6f} s (simulation reset): PID restarted", s))

    def measured(self, s: int, names: Sequence[str], pos: np.ndarray, vel: np.ndarray
                 ) -> tuple[tuple[np.ndarray, np.ndarray] | None, str, str]:
        """The actuators' measured (position, velocity) of a joint_states message stamped ``s``, or None;
        a warning why it is ignored, and an error said once for names that lack actuators."""
        idx, new = self.state_index.lookup(names)
        if idx is None:
            return None, "", (f"joint_states: names {list(names)} lack actuator(s) of {list(ACTUATOR_NAMES)}; "
                              "messages with these names are ignored") if new else ""
        if pos.shape[0] <= idx.max() or vel.shape[0] <= idx.max():
            return None, "joint_states without positions/velocities ignored", ""
        xm, vm = pos[idx], vel[idx]
        if not math.isfinite(float(xm.sum() + vm.sum())):
            return None, f"joint_states at {s * 1e-9:.6f} s has non-finite values: ignored", ""
        return (xm, vm), "", ""

    def sampled_setpoint(self, s: int, xm: np.ndarray, vm: np.ndarray) -> tuple | None:
        """With source ``trajectory``: the setpoint of the state stamped ``s``, as a decoded ActuatorSetpoints."""
        if self.source != "trajectory":
            return None
        xs, vs, acc = self.follower.sample(s, xm, vm)
        return (s, STATUS_OK, ACTUATOR_NAMES, xs, vs, acc, _NO_STATE, _NO_STATE, _NO_STATE)

    def answer(self, s: int, xm: np.ndarray, vm: np.ndarray, setpoint: tuple) -> Answer:
        """The efforts for the state (xm, vm) stamped ``s`` and its decoded setpoint: an unusable
        setpoint is held at once (lockstep must not wait for the simulator's effort timeout)."""
        _, _, names, xs, vs, _, q, qd, qdd = setpoint
        idx, new = self.setpoint_index.lookup(names)
        unknown = (f"setpoints: names {list(names)} lack actuator(s) of {list(ACTUATOR_NAMES)}; messages with these "
                   "names are ignored") if idx is None and new else ""
        if idx is not None and xs.shape[0] == len(idx) and vs.shape[0] == len(idx):
            xs, vs = xs[idx], vs[idx]
        else:
            xs, vs = np.full(6, math.nan), np.full(6, math.nan)
        ctl = self.controller
        xs, vs, why = ctl.limit_setpoint(xs, vs, xm)
        self._report_limits(s, why)
        q, qd, qdd = (v if v.shape[0] == 12 else None for v in (q, qd, qdd))
        if ctl.config.feedforward and q is None:  # (a trajectory: the actuators only)
            self.ignored("feedforward", "feed-forward is off while the setpoints carry no planned full state q, qd, "
                                        "qdd (a JointTrajectory has the actuators only): the PID alone", s)
        try:
            out = ctl.step(xs, vs, xm, vm, q, qd, qdd)
        except ValueError as exc:
            return Answer(None, f"no effort for t = {s * 1e-9:.6f} s: {exc}", why, unknown_names=unknown)
        error = ""
        if not math.isfinite(float(out.sum())):  # never send NaN
            error = f"non-finite efforts at t = {s * 1e-9:.6f} s: sending zeros"
            out = np.zeros(6)
        self.steps += 1
        dec = self.state_decimation
        return Answer(out, error, why, dec == 1 or self.steps % dec == 0, unknown)

    def _report_limits(self, s: int, why: str) -> None:
        """A limited setpoint counts; /diagnostics when limiting starts and when it ends."""
        if why:
            self.setpoints_limited += 1
            if not self._limited:
                self._limited = True
                self.events.append((1, f"setpoint for t = {s * 1e-9:.6f} s limited to the robot: {why}", s))
        elif self._limited:
            self._limited = False
            self.events.append((0, f"setpoints within the robot's limits again at t = {s * 1e-9:.6f} s "
                                   f"({self.setpoints_limited} limited so far)", s))

    def status(self) -> dict[str, Any]:
        """The values of the controller's diagnostics."""
        return {"steps": self.steps, "setpoints_limited": self.setpoints_limited}
