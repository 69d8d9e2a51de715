"""Launch the simulator, planner and controller nodes of redundant_pkm (a normal ROS 2 install).

    ros2 launch redundant_pkm pkm.launch.py
    ros2 launch redundant_pkm pkm.launch.py scenario:=paper_3rrr
    ros2 launch redundant_pkm pkm.launch.py scenario:=/path/to/my_scenario.yaml
    ros2 launch redundant_pkm pkm.launch.py namespace:=r1     # a second robot: namespace:=r2

Each node gets its own parameter file (config/<node>.yaml) and then the scenario file
(config/scenarios/<scenario>, a ROS 2 parameter file with "/**", "simulator", "planner" and
"controller" sections), which overrides it.  The scenario is resolved by the same function
as `pkm launch` (pkm_tools.launch.scenario_path): a bundled name with or without .yaml,
or a path.  Planner and controller run on the simulator's /clock (use_sim_time: true).
With `namespace:=r1` the nodes run in /r1 and /clock, /tf, /tf_static and /diagnostics are
remapped to /r1/clock etc. (pkm_ros.names), so two robots share a domain without crosstalk.
In the PyPI venv, where the launch package is not available,
`pkm launch [SCENARIO] [--namespace NS]` does the same.  The scenario's `launcher` section
(respawn, respawn_delay: pkm_sim.launch_options) sets launch_ros's respawn of the planner
and controller.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from pkm_ros.names import namespace_remaps, normalize_namespace
from pkm_sim.launch_options import read_launcher_options
from pkm_tools.launch import NODE_MODULES, SIM_TIME_NODES, config_dir, scenario_path

PACKAGE = "redundant_pkm"


def _nodes(context, *args, **kwargs):
    scenario = str(scenario_path(LaunchConfiguration("scenario").perform(context)))
    namespace = normalize_namespace(LaunchConfiguration("namespace").perform(context), "launch argument namespace")
    opts = read_launcher_options(scenario)  # the scenario's launcher section: respawn (planner, controller)
    nodes = []
    for name in NODE_MODULES:  # simulator, planner, controller (the executables of setup.py)
        params = [str(config_dir() / f"{name}.yaml"), scenario]
        if name in SIM_TIME_NODES:
            params.append({"use_sim_time": True})
        nodes.append(Node(package=PACKAGE, executable=name, name=name, namespace=namespace or None, output="screen",
                          parameters=params, remappings=namespace_remaps(namespace),
                          respawn=name in opts.respawn, respawn_delay=opts.respawn_delay))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_3prrr",
                              description="scenario parameter file: a name in config/scenarios (with or without "
                                          ".yaml) or a path"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="ROS namespace of the node set (e.g. r1; empty = root); /clock, /tf, "
                                          "/tf_static and /diagnostics are remapped under it"),
        OpaqueFunction(function=_nodes),
    ])
