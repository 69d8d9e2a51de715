"""pkm_planner: the ROS-free planner core.

* :mod:`.trajectory`: pick-and-place pose paths, rest-to-rest quintic time law.
* :mod:`.redundancy`: strategies for the redundant sliders zeta(t) (none, fixed, gradient flow
  of eq. 22), registered by name.
* :mod:`.setpoints`: actuator setpoints from the pose and zeta (IK + Jacobians), the
  :class:`Planner` that the ROS planner node wraps.
"""
from .trajectory import PAPER_END, PAPER_START, PickAndPlace, PosePath, paper_path, quintic

__all__ = ["PAPER_END", "PAPER_START", "PickAndPlace", "PosePath", "paper_path", "quintic"]
