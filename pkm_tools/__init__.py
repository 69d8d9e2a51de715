"""User-facing tools built on the ROS-free cores (pkm_sim, pkm_planner, pkm_control).

:mod:`pkm_tools.sweep`: design studies on Dask (``pkm sweep``).
"""
