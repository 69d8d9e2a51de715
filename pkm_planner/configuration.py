"""The planner node's flat parameters as core objects (ROS-free): the plan, the goal settings,
the parameters of each strategy, and the check of a change before it is taken."""
from __future__ import annotations

from typing import Any, Mapping

from pkm_sim.errors import ConfigError, SingularConfigurationError, UnreachablePoseError
from pkm_sim.params import flatten_params
from pkm_sim.robot import load_robot

from .goals import GoalSettings
from .moves import MoveLimits
from .redundancy import strategy_names
from .setpoints import Planner, strategy_parameters, unreachable_reason

__all__ = ["NODE_PARAMETERS", "core_params", "goal_settings", "strategy_params", "checked_change"]

#: parameters of the node itself (publishing), not of the plan
NODE_PARAMETERS = ("control_period", "lookahead_steps", "frame_id", "qos_depth")

_LIMIT_KEYS = ("linear_speed", "linear_acceleration", "angular_speed", "angular_acceleration", "stop_time")
_GOAL_KEYS = ("feedback_rate", "position_tolerance", "orientation_tolerance", "settle_time", "max_delay")


def core_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters of :meth:`Planner.from_params` (``branches`` [] is the robot's default)."""
    core = {k: v for k, v in params.items() if k not in NODE_PARAMETERS and not k.startswith("goal.")}
    if core.get("branches") is not None and len(core["branches"]) == 0:
        core["branches"] = None
    return core


def goal_settings(params: Mapping[str, Any]) -> GoalSettings:
    """The ``goal.*`` parameters as :class:`~pkm_planner.goals.GoalSettings`."""
    limits = MoveLimits(*(params[f"goal.{k}"] for k in _LIMIT_KEYS))
    return GoalSettings(limits, *(params[f"goal.{k}"] for k in _GOAL_KEYS))


def strategy_params(params: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The parameters of each strategy by name, for goals that choose one."""
    flat = flatten_params(core_params(params))
    return {name: strategy_parameters(flat, name) for name in strategy_names()}


def checked_change(params: Mapping[str, Any], changes: Mapping[str, Any]) -> tuple[Planner, GoalSettings]:
    """The plan and goal settings of ``params`` updated by ``changes``; ValueError("rejected: ...")
    if the plan cannot be built, leaves the workspace or has no valid start."""
    new = {**params, **changes}
    try:
        load_robot(new["robot"])
        plan = Planner.from_params(core_params(new))
    except (ConfigError, ValueError, UnreachablePoseError, SingularConfigurationError) as exc:
        alone = {k for k in changes if k.startswith("path.")}
        hint = ("; path.poses, path.durations and path.holds change together: set them in one request "
                "(pkm param set planner path.poses [...] path.durations [...] path.holds [...], or the "
                "set_parameters_atomically service)") if alone and len(alone) < 3 and "entries" in str(exc) else ""
        raise ValueError(f"rejected: {exc}{hint}") from None
    why = unreachable_reason(plan)
    if why:
        raise ValueError(f"rejected: {why}")
    try:
        plan.setpoint(plan.path.start_time)
        settings = goal_settings(new).validate()
    except (UnreachablePoseError, SingularConfigurationError, ValueError) as exc:
        raise ValueError(f"rejected: the plan has no valid start: {exc}") from None
    return plan, settings
