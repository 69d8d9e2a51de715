"""Launch the simulator, planner and controller nodes of redundant_pkm (a normal ROS 2 install).

    ros2 launch redundant_pkm pkm.launch.py
    ros2 launch redundant_pkm pkm.launch.py scenario:=paper_3rrr
    ros2 launch redundant_pkm pkm.launch.py scenario:=/path/to/my_scenario.yaml
    ros2 launch redundant_pkm pkm.launch.py namespace:=r1     # a second robot: namespace:=r2
    ros2 launch redundant_pkm pkm.launch.py scenario:=goals_3prrr start_paused:=true
    ros2 launch redundant_pkm pkm.launch.py planner:=false    # your planner: pkm/joint_trajectory

Each node gets its own parameter file (config/<node>.yaml) and then the scenario file
(config/scenarios/<scenario>, a ROS 2 parameter file with "/**", "simulator", "planner" and
"controller" sections), which overrides it.  The scenario is resolved by the same function
as `pkm launch` (pkm_tools.launch.scenario_path): a bundled name with or without .yaml,
or a path.  Planner and controller run on the simulator's /clock (use_sim_time: true).
With `namespace:=r1` the nodes run in /r1 and /clock, /tf, /tf_static and /diagnostics are
remapped to /r1/clock etc. (pkm_ros.names), so two robots share a domain without crosstalk.
In the PyPI venv, where the launch package is not available,
`pkm launch [SCENARIO] [--namespace NS]` does the same.  The scenario's `launcher` section
(respawn, respawn_delay: pkm_tools.launch.launcher_options) sets launch_ros's respawn of the planner
and controller.  `planner:=false` (`pkm launch --no-planner`) leaves the planner out: the
controller follows trajectory_msgs/JointTrajectory on pkm/joint_trajectory and the simulator
starts without a planner; `start_paused:=true` (`--start-paused`) starts the simulation paused.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from pkm_ros.names import namespace_remaps, normalize_namespace
from pkm_tools.launch import (NODE_MODULES, SIM_TIME_NODES, config_dir, mode_overrides, read_launcher_options,
                              scenario_path)

PACKAGE = "redundant_pkm"


def _nodes(context, *args, **kwargs):
    scenario = str(scenario_path(LaunchConfiguration("scenario").perform(context)))
    namespace = normalize_namespace(LaunchConfiguration("namespace").perform(context), "launch argument namespace")
    opts = read_launcher_options(scenario)  # the scenario's launcher section: respawn (planner, controller)
    with_planner = _flag(context, "planner")
    extra = mode_overrides(with_planner, _flag(context, "start_paused"))  # as pkm launch --no-planner, --start-paused
    nodes = []
    for name in NODE_MODULES:  # simulator, planner, controller (the executables of setup.py)
        if name == "planner" and not with_planner:
            continue
        params = [str(config_dir() / f"{name}.yaml"), scenario]
        if name in SIM_TIME_NODES:
            params.append({"use_sim_time": True})
        if extra[name]:
            params.append(extra[name])
        nodes.append(Node(package=PACKAGE, executable=name, name=name, namespace=namespace or None, output="screen",
                          parameters=params, remappings=namespace_remaps(namespace),
                          respawn=name in opts.respawn, respawn_delay=opts.respawn_delay))
    return nodes


def _flag(context, name):
    """A true/false launch argument (launch's own spelling: true, false, 1, 0, in any case)."""
    value = LaunchConfiguration(name).perform(context).strip().lower()
    if value not in ("true", "false", "1", "0"):
        raise ValueError(f"launch argument {name}:={value!r}: valid: true or false")
    return value in ("true", "1")


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_3prrr",
                              description="scenario parameter file: a name in config/scenarios (with or without "
                                          ".yaml) or a path"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="ROS namespace of the node set (e.g. r1; empty = root); /clock, /tf, "
                                          "/tf_static and /diagnostics are remapped under it"),
        DeclareLaunchArgument("planner", default_value="true",
                              description="start the planner (false: the controller follows pkm/joint_trajectory, "
                                          "a planner of your own)"),
        DeclareLaunchArgument("start_paused", default_value="false",
                              description="start the simulation paused (pkm/set_simulation_state plays it)"),
        OpaqueFunction(function=_nodes),
    ])
