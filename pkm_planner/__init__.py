"""pkm_planner: the ROS-free planner core, and its ROS adapter in :mod:`.ros`.

* :mod:`.trajectory`: pick-and-place pose paths, rest-to-rest quintic time law, the paper path.
* :mod:`.redundancy`: strategies for the redundant sliders zeta(t) (``none``, ``fixed``), registered
  by name (:func:`register_strategy`); :mod:`.gradient_flow` the ``gradient`` strategy (eq. 22) over
  the objective phi of :mod:`.phi`; :mod:`.optimized` the ``optimized`` one.
* :mod:`.setpoints`: actuator setpoints from the pose and zeta (IK + Jacobians), the
  :class:`Planner`, :func:`unreachable_reason` (does a plan leave the workspace).
* :mod:`.moves`: moves planned at run time from a moving state, their durations from limits, stops,
  the checks of a plan (reach, type-II crossings).
* :mod:`.goals`: the rules of goals (acceptance, preemption, cancel, success) in
  :class:`~pkm_planner.goals.GoalPlanner`; :mod:`.goal_types` what a goal is made of.
* :mod:`.stream`: the setpoints to publish for each clock (look-ahead, hold, the plan pending
  until the next reset), what the planner node publishes; :mod:`.configuration` its parameters
  as core objects.
"""
from .gradient_flow import GradientFlow
from .phi import PhiParams, phi_terms
from .redundancy import STRATEGIES, FixedZeta, NoRedundancy, RedundancyStrategy, make_strategy, register_strategy, strategy_names
from .setpoints import Planner, Setpoint, actuator_setpoints, load_planner_params, unreachable_reason
from .trajectory import PAPER_END, PAPER_START, PickAndPlace, PosePath, paper_path, quintic

__all__ = [
    "PAPER_END", "PAPER_START", "PickAndPlace", "PosePath", "paper_path", "quintic",
    "STRATEGIES", "FixedZeta", "GradientFlow", "NoRedundancy", "PhiParams", "RedundancyStrategy",
    "make_strategy", "phi_terms", "register_strategy", "strategy_names",
    "Planner", "Setpoint", "actuator_setpoints", "load_planner_params", "unreachable_reason",
]
