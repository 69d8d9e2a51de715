"""``pkm launch``: the three nodes as processes with a scenario's parameters (a stand-in for
``ros2 launch redundant_pkm pkm.launch.py`` where the launch package is not installed).

Each node runs as ``python -m <module> --ros-args -r __node:=<name> --params-file
config/<name>.yaml --params-file SCENARIO [-p ...]`` in its own process group.  With
``record`` the simulator starts paused, the recorder waits until it is matched with
every publisher, then starts the simulation, so the bag holds every message from the
first one.  With ``until`` (s of sim time, > 0; it replaces the scenario's ``end_time``, earlier
or later) the simulator stops there and everything is shut down cleanly once the last
messages are in; Ctrl-C, SIGTERM and SIGHUP do the same at any time (the simulator is
paused first, so the bag holds every message up to its last step).  The nodes also stop if
the launcher is killed (:mod:`pkm_ros.parent_death`), and planner and controller may be
respawned (:mod:`.launcher_options`).  Without the planner (``planner=False``, ``pkm launch
--no-planner``) the controller follows ``pkm/joint_trajectory`` (``setpoint_source: trajectory``)
and the simulator starts without waiting for a planner; ``start_paused`` leaves the simulation
paused (recording too) until ``pkm/set_simulation_state`` plays it.

With ``namespace`` (``pkm launch --namespace r1``) each node also gets ``-r __ns:=/r1`` and
the remaps of :func:`pkm_ros.names.namespace_remaps` (``/clock``, ``/tf``, ``/tf_static``,
``/diagnostics`` -> ``/r1/...``), so several node sets share one domain without crosstalk;
the recorder and the simulation-control calls of the launch follow the same names.

Its modules: :mod:`.node_set` (the nodes, the scenario resolver, each node's command line; the
launch file uses it too), :mod:`.launcher_options` (a scenario's ``launcher`` section),
:mod:`.overrides` (``--set`` and ``--until`` checked), :mod:`.cpu_layout`, :mod:`.plan` (every
check, before anything starts), :mod:`.processes`, :mod:`.recording` and :mod:`.run` (one launch).
"""
from . import cpu_layout
from .launcher_options import read_launcher_options, respawn_set
from .node_set import NODE_MODULES, SIM_TIME_NODES, config_dir, mode_overrides, node_command, scenario_path, scenarios_dir
from .processes import NodeProcesses, stop_process_group
from .run import LaunchResult, NodeSetRunningError, launch

__all__ = ["cpu_layout", "read_launcher_options", "respawn_set", "NODE_MODULES", "SIM_TIME_NODES",
           "config_dir", "mode_overrides", "node_command", "scenario_path", "scenarios_dir", "NodeProcesses",
           "stop_process_group", "LaunchResult", "NodeSetRunningError", "launch"]
