"""The paper's experiment: run matrix, runs on the ROS-free core or through the
node set, summary, figures, animation and the results section of docs/results.md.

    python -m pkm_tools.experiment [--no-ros] [--out results] [--runs PATTERN]

Modules: :mod:`.spec` (run matrix), :mod:`.runs` (ROS-free lockstep loop),
:mod:`.ros_runs` (the node set in lockstep, bags), :mod:`.record` (time series),
:mod:`.summary`, :mod:`.figures`, :mod:`.animation`, :mod:`.results_doc`, :mod:`.app`.
Importing this package does not import rclpy or matplotlib.
"""
from .spec import CONFIGURATIONS, FIXED_ZETA, REDUNDANT_PLANNERS, RunSpec, run_matrix, select_runs


def run_experiment(argv=None) -> int:
    """Entry point (``python -m pkm_tools.experiment`` / ``pkm experiment``); returns the exit status."""
    from .app import run_experiment as _run

    return _run(argv)


__all__ = ["CONFIGURATIONS", "FIXED_ZETA", "REDUNDANT_PLANNERS", "RunSpec", "run_matrix", "select_runs",
           "run_experiment"]
