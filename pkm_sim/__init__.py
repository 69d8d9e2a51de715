"""pkm_sim: the ROS-free model of planar (P)RRR parallel manipulators.

Kinematics (paper eq. 1-8), dynamics (eq. 9-20), forward dynamics of the DAE
(eq. 21), the :class:`Simulator`, and the session over it that the ROS simulator node
(:mod:`pkm_sim.ros`) wraps (:mod:`pkm_sim.simulation_loop`).
"""
from .errors import ConfigError, ConvergenceError, SingularConfigurationError, UnreachablePoseError
from .robot import (
    ACTUATOR_NAMES,
    JOINT_NAMES,
    Q_NAMES,
    RobotDescription,
    load_robot,
    robot_names,
)
from . import kinematics  # eq. 1-8
from . import dynamics  # eq. 9-20
from .integrators import INTEGRATORS  # eq. 21 and the index-1 KKT form
from .sim_state import SimState
from .simulator import Simulator

__all__ = [
    "ACTUATOR_NAMES", "JOINT_NAMES", "Q_NAMES", "RobotDescription", "load_robot", "robot_names",
    "ConfigError", "ConvergenceError", "SingularConfigurationError", "UnreachablePoseError",
    "kinematics", "dynamics", "INTEGRATORS", "SimState", "Simulator",
]
