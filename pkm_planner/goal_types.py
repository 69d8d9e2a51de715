"""What a goal is made of (ROS-free): the request, the settings, the measured state, the
progress and the outcome, the goal record :class:`~pkm_planner.goals.GoalPlanner` follows, and
the outcome and phase codes of pkm_msgs/action/MoveTo."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from pkm_sim.errors import ConfigError, UnreachablePoseError
from pkm_sim.robot import RobotDescription

from .moves import MoveLimits
from .redundancy import RedundancyStrategy
from .trajectory import PosePath

__all__ = ["GoalRequest", "GoalSettings", "GoalRejected", "Goal", "OptimizedStage", "Outcome", "Progress", "Measured",
           "measured_state", "planar_pose", "wrap", "MAX_POSES", "REST", "SUCCEEDED", "PREEMPTED", "CANCELED", "RESET",
           "NOT_SETTLED", "UNREACHABLE", "SHUTDOWN", "MOVING", "SETTLING", "STOPPING", "OUTCOME_NAMES"]

#: outcome codes (the constants of pkm_msgs/action/MoveTo's result, same values)
SUCCEEDED, PREEMPTED, CANCELED, RESET, NOT_SETTLED, UNREACHABLE, SHUTDOWN = range(7)
OUTCOME_NAMES = ("succeeded", "preempted", "canceled", "reset", "not settled", "unreachable", "shutdown")
#: phases of a goal (pkm_msgs/GoalProgress PHASE_*)
MOVING, SETTLING, STOPPING = range(3)
#: m/s, m/s^2 (and rad): rates below this count as rest (an optimised move starts from rest)
REST = 1e-9
#: the most poses a goal's path may have (each is checked along its move at once)
MAX_POSES = 256


class GoalRejected(ValueError):
    """A goal the planner cannot follow; ``str()`` is the reason on one line."""


@dataclass(frozen=True)
class GoalRequest:
    """A goal: ``poses`` (n, 3) [x m, y m, alpha rad]; ``durations`` (s, per move, 0: from the
    limits); ``holds`` (s, rest at each pose); ``strategy`` ("" = the planner's); ``zeta`` (m, for
    ``fixed``); ``allow_singular``; ``label`` (for logs); ``stamp_ns`` (sim time from which it may
    start, 0: at once)."""

    poses: Any
    durations: Sequence[float] = ()
    holds: Sequence[float] = ()
    strategy: str = ""
    zeta: Sequence[float] = ()
    allow_singular: bool = False
    label: str = "goal"
    stamp_ns: int = 0


@dataclass(frozen=True)
class GoalSettings:
    """The ``goal.*`` parameters of the planner node (SI): move limits, feedback rate (Hz of sim
    time), the tolerances of success (m, rad), the settle time (s), the largest stamp lead (s)."""

    limits: MoveLimits = field(default_factory=MoveLimits)
    feedback_rate: float = 20.0
    position_tolerance: float = 1e-3
    orientation_tolerance: float = 0.01
    settle_time: float = 1.0
    max_delay: float = 60.0

    def validate(self) -> "GoalSettings":
        self.limits.validate()
        for name, lo, unit in (("feedback_rate", 0.0, "Hz of sim time"), ("position_tolerance", 0.0, "m"),
                               ("orientation_tolerance", 0.0, "rad"), ("settle_time", 0.0, "s"),
                               ("max_delay", 0.0, "s")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and lo < v <= 1e9):
                raise ConfigError(f"parameter 'goal.{name}' has value {v!r}; valid: a number in ({lo:g}, 1e9] {unit}")
        return self


@dataclass(frozen=True)
class Measured:
    """The measured state of one joint_states message: stamp (ns), pose (3,) (m, m, rad), type-II
    margin |det A|/(l3^3 h) (unit-free), slider positions (3,) m."""

    stamp_ns: int
    pose: np.ndarray
    margin: float
    zeta: np.ndarray


def measured_state(robot: RobotDescription, stamp_ns: int, q9: Sequence[float]) -> Measured:
    """Pose and type-II margin from the 9 chain joints of joint_states (q order, m and rad).

    The platform points C_i = A_i + l2 e(theta_i) + l3 e(beta_i) (eq. 1-2) give alpha from the
    direction of C_2 - C_1 (which is h (e(alpha + gamma_2 + pi/2) - e(alpha + gamma_1 + pi/2)))
    and the centre as the mean of C_i - h e(alpha + gamma_i + pi/2); the margin is |det| of the
    normalised A (:func:`pkm_sim.kinematics.normalized_A_rows`), in plain floats (once per period).
    """
    g = robot.gamma
    C = []
    for i in range(3):
        z, th, be = float(q9[3 * i]), float(q9[3 * i + 1]), float(q9[3 * i + 2])
        gi = float(g[i])
        C.append((robot.a * math.cos(gi + math.pi / 2) + z * math.cos(gi) + robot.l2 * math.cos(th)
                  + robot.l3 * math.cos(be),
                  robot.a * math.sin(gi + math.pi / 2) + z * math.sin(gi) + robot.l2 * math.sin(th)
                  + robot.l3 * math.sin(be)))
    ref = math.atan2(math.sin(g[1] + math.pi / 2) - math.sin(g[0] + math.pi / 2),
                     math.cos(g[1] + math.pi / 2) - math.cos(g[0] + math.pi / 2))
    al = math.atan2(C[1][1] - C[0][1], C[1][0] - C[0][0]) - ref
    al = math.atan2(math.sin(al), math.cos(al))
    h = robot.h
    x = sum(C[i][0] - h * math.cos(al + g[i] + math.pi / 2) for i in range(3)) / 3.0
    y = sum(C[i][1] - h * math.sin(al + g[i] + math.pi / 2) for i in range(3)) / 3.0
    rows = []
    for i in range(3):
        be = float(q9[3 * i + 2])
        rows.append((math.cos(be), math.sin(be), math.sin(be - g[i] - al - math.pi / 2)))
    r0, r1, r2 = rows
    det = (r0[0] * (r1[1] * r2[2] - r1[2] * r2[1]) - r0[1] * (r1[0] * r2[2] - r1[2] * r2[0])
           + r0[2] * (r1[0] * r2[1] - r1[1] * r2[0]))
    return Measured(int(stamp_ns), np.array([x, y, al]), abs(det),
                    np.array([float(q9[0]), float(q9[3]), float(q9[6])]))


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: ``code`` (SUCCEEDED ...), a one-line ``message``, the measured pose at the
    end (None if never measured), its errors to the goal (m, rad), the smallest measured margin, the
    start (ns) and duration (s) of the move."""

    code: int
    message: str
    final_pose: np.ndarray | None
    position_error: float
    orientation_error: float
    min_margin: float
    start_ns: int
    duration: float

    @property
    def success(self) -> bool:
        return self.code == SUCCEEDED


@dataclass(frozen=True)
class Progress:
    """What a feedback says (pkm_msgs/GoalProgress): see the message for the fields."""

    stamp_ns: int
    label: str
    phase: int
    progress: float
    time_remaining: float
    planned_pose: np.ndarray
    measured: Measured | None
    position_error: float
    orientation_error: float
    distance_remaining: float


def wrap(a: float) -> float:
    """``a`` (rad) wrapped into (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def planar_pose(frame_id: str, frame: str, position: Sequence[float], orientation: Sequence[float]) -> np.ndarray:
    """[x m, y m, alpha rad] of a pose message (``position`` x, y, z; ``orientation`` the quaternion
    x, y, z, w) in ``frame`` ("" counts as it); z is ignored and alpha is the yaw.  GoalRejected for
    another frame, a non-finite value or an orientation that is not a rotation about z.

    >>> [round(float(v), 6) for v in planar_pose("", "world", (0.1, 0.0, 0.3), (0.0, 0.0, 0.0, 1.0))]
    [0.1, 0.0, 0.0]
    """
    if frame_id not in ("", frame):
        raise GoalRejected(f"frame_id {frame_id!r}: valid: the planner's frame_id {frame!r} (or empty)")
    x, y, _ = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in orientation)
    if not all(math.isfinite(v) for v in (x, y, qx, qy, qz, qw)):
        raise GoalRejected(f"pose ({x}, {y}) / orientation ({qx}, {qy}, {qz}, {qw}): valid: finite numbers")
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if norm < 1e-9 or math.hypot(qx, qy) > 1e-6 * norm:
        raise GoalRejected(f"orientation (x, y, z, w) = ({qx:g}, {qy:g}, {qz:g}, {qw:g}) is not a rotation about z "
                           "(x and y must be 0, the norm > 0): a planar robot turns about z only")
    return np.array([x, y, 2.0 * math.atan2(qz, qw)])


class OptimizedStage:
    """The optimised move of a goal, computed outside the lock: from rest at ``k_rest``."""

    def __init__(self, build: Callable[[float], PosePath], make: Callable[[PosePath], RedundancyStrategy],
                 k_rest: int) -> None:
        self.build = build
        self.make = make
        self.k_rest = k_rest
        self.path: PosePath | None = None
        self.strategy: RedundancyStrategy | None = None
        self.error: str | None = None
        self.done = False
        self.started = False

    def compute(self, t_rest: float) -> None:
        """The profile for the move from rest at ``t_rest`` (s): seconds of SLSQP, once."""
        try:
            self.path = self.build(t_rest)
            self.strategy = self.make(self.path)
        except Exception as exc:  # noqa: BLE001 - whatever the optimiser raised, the goal ends with it (never waits on)
            self.error = f"{type(exc).__name__}: {exc}" if not isinstance(exc, (ConfigError, UnreachablePoseError)) \
                else str(exc)
        self.done = True


class Goal:
    """A goal the planner follows (or will, from ``k_start``)."""

    def __init__(self, number: int, request: GoalRequest, target: np.ndarray, k_start: int, dt: float) -> None:
        self.number = number
        self.request = request
        self.label = request.label
        self.target = target  #: (3,) the last pose of the goal, alpha as the plan reaches it
        self.k_start = k_start
        self.t_start = k_start * dt  #: s, when its move starts (the optimised move: when it does)
        self.t_end = self.t_start  #: s, when its plan ends (then it settles)
        self.t_stop = self.t_start  #: s, when a cancel's stop began
        self.phase = MOVING
        self.started = False
        self.min_margin = math.inf
        self.outcome: Outcome | None = None
        self.handle: Any = None  #: the adapter's (an action goal handle), None for the goal topic
        self.plan: tuple[PosePath, RedundancyStrategy] | None = None  # followed from k_start
        self.stage: OptimizedStage | None = None  # the optimised move, after the plan (a stop or a hold)
        self.next_feedback = self.t_start


