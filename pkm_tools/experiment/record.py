"""Time series of one experiment run (what the figures and the summary are computed from).

State samples are taken at t_k = k dt for k = 0..N (N control periods); the
setpoint, the effort and the wrench of period k (held from t_k to t_k+1) have
index k = 0..N-1.  SI units, radians; orders as in ``docs/architecture.md``:
q in eq. 14 order, actuators (efforts, setpoints) in eq. 8 order.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RunRecord"]

_ARRAYS = (
    "t", "q", "qd", "pose", "pose_desired", "type2_margin", "det_A_normalized", "constraint_residual",
    "setpoint_position", "setpoint_velocity", "setpoint_acceleration",
    "plan_q", "plan_qd", "plan_qdd", "effort", "wrench", "saturated",
)


@dataclass
class RunRecord:
    """Recorded run.  Shapes: N+1 state samples, N control periods.

    t (N+1,) s; q, qd (N+1, 12) actual state (eq. 14 order); pose (N+1, 3) actual
    [x, y, alpha]; pose_desired (N+1, 3) the path; type2_margin, det_A_normalized,
    constraint_residual (N+1,) of the actual state (unit-free, unit-free, m);
    setpoint_position/velocity/acceleration (N, 6) actuator order (rad, m and rates);
    plan_q, plan_qd, plan_qdd (N, 12) the planned full state (IK of the plan);
    effort (N, 6) applied efforts (N m, N); wrench (N, 3) disturbance [Fx, Fy, Mz];
    saturated (N, 6) bool, controller output clamped.
    """

    name: str
    mode: str  #: "core" (ROS-free) or "ros"
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    pose: np.ndarray
    pose_desired: np.ndarray
    type2_margin: np.ndarray
    det_A_normalized: np.ndarray
    constraint_residual: np.ndarray
    setpoint_position: np.ndarray
    setpoint_velocity: np.ndarray
    setpoint_acceleration: np.ndarray
    plan_q: np.ndarray
    plan_qd: np.ndarray
    plan_qdd: np.ndarray
    effort: np.ndarray
    wrench: np.ndarray
    saturated: np.ndarray
    completed: bool = True
    error: str = ""  #: why the run stopped early (empty if completed)
    wall_time_s: float = 0.0
    bag: str | None = None
    notes: list[str] = field(default_factory=list)  #: planner / controller warnings worth reporting
    planner_params: dict = field(default_factory=dict)  #: parameters of the redundancy strategy
    info: str = ""  #: how the run went on this machine (not physics: e.g. the node processes' exit codes)

    @property
    def n_steps(self) -> int:
        return int(self.effort.shape[0])

    @property
    def zeta(self) -> np.ndarray:
        """(N+1, 3) actual slider positions, m."""
        return self.q[:, [0, 3, 6]]

    @property
    def zeta_planned(self) -> np.ndarray:
        """(N, 3) planned slider positions, m."""
        return self.plan_q[:, [0, 3, 6]]

    def save(self, path: str | Path) -> Path:
        """Write the record as a compressed ``.npz`` (arrays) with its metadata as JSON inside."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"name": self.name, "mode": self.mode, "completed": self.completed, "error": self.error,
                "wall_time_s": self.wall_time_s, "bag": self.bag, "notes": self.notes,
                "planner_params": self.planner_params, "info": self.info}
        np.savez_compressed(path, meta=np.array(json.dumps(meta)), **{k: getattr(self, k) for k in _ARRAYS})
        return path

    @classmethod
    def load(cls, path: str | Path) -> "RunRecord":
        with np.load(path, allow_pickle=False) as z:
            meta: dict[str, Any] = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in _ARRAYS}
        return cls(**meta, **arrays)
