"""pkm_planner: the ROS-free planner core.

* :mod:`.trajectory`: pick-and-place pose paths, rest-to-rest quintic time law, the paper path.
* :mod:`.redundancy`: strategies for the redundant sliders zeta(t) (``none``, ``fixed``,
  ``gradient`` = the gradient flow of eq. 22), registered by name (:func:`register_strategy`).
* :mod:`.setpoints`: actuator setpoints from the pose and zeta (IK + Jacobians), the
  :class:`Planner`, :func:`unreachable_reason` (does a plan leave the workspace).
* :mod:`.moves`: moves planned at run time from a moving state, their durations from limits, stops,
  the checks of a plan (reach, type-II crossings).
* :mod:`.goals`: the rules of goals (acceptance, preemption, cancel, success) and the planner core
  the ROS planner node wraps (:class:`~pkm_planner.goals.GoalPlanner`).
"""
from .redundancy import (
    STRATEGIES,
    FixedZeta,
    GradientFlow,
    NoRedundancy,
    PhiParams,
    RedundancyStrategy,
    make_strategy,
    phi_terms,
    register_strategy,
    strategy_names,
)
from .setpoints import Planner, Setpoint, actuator_setpoints, load_planner_params, unreachable_reason
from .trajectory import PAPER_END, PAPER_START, PickAndPlace, PosePath, paper_path, quintic

__all__ = [
    "PAPER_END", "PAPER_START", "PickAndPlace", "PosePath", "paper_path", "quintic",
    "STRATEGIES", "FixedZeta", "GradientFlow", "NoRedundancy", "PhiParams", "RedundancyStrategy",
    "make_strategy", "phi_terms", "register_strategy", "strategy_names",
    "Planner", "Setpoint", "actuator_setpoints", "load_planner_params", "unreachable_reason",
]
