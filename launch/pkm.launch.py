"""Launch the simulator, planner and controller nodes of redundant_pkm (a normal ROS 2 install).

    ros2 launch redundant_pkm pkm.launch.py
    ros2 launch redundant_pkm pkm.launch.py scenario:=paper_3rrr.yaml
    ros2 launch redundant_pkm pkm.launch.py scenario:=/path/to/my_scenario.yaml
    ros2 launch redundant_pkm pkm.launch.py namespace:=r1     # a second robot: namespace:=r2

Each node gets its own parameter file (config/<node>.yaml) and then the scenario file
(config/scenarios/<scenario>, a ROS 2 parameter file with "/**", "simulator", "planner" and
"controller" sections), which overrides it.  With `namespace:=r1` the nodes run in /r1 and
/clock, /tf, /tf_static and /diagnostics are remapped to /r1/clock etc. (pkm_sim.names), so
two robots share a domain without crosstalk.  The scenario's `launcher` section (respawn,
respawn_delay: pkm_sim.launch_options) sets launch_ros's respawn of the planner and controller.  In the PyPI venv, where the launch package
is not available, `pkm launch [SCENARIO] [--namespace NS]` does the same.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "redundant_pkm"


def _nodes(context, *args, **kwargs):
    from pkm_sim.launch_options import read_launcher_options  # installed with this package
    from pkm_sim.names import namespace_remaps, normalize_namespace

    share = get_package_share_directory(PACKAGE)
    scenario = LaunchConfiguration("scenario").perform(context)
    if not os.path.isabs(scenario):
        scenario = os.path.join(share, "config", "scenarios", scenario)
    namespace = normalize_namespace(LaunchConfiguration("namespace").perform(context), "launch argument namespace")
    opts = read_launcher_options(scenario)  # the scenario's launcher section: respawn (planner, controller)
    nodes = []
    for name in ("simulator", "planner", "controller"):
        params = [os.path.join(share, "config", f"{name}.yaml"), scenario]
        nodes.append(Node(package=PACKAGE, executable=name, name=name, namespace=namespace or None, output="screen",
                          parameters=params, remappings=namespace_remaps(namespace),
                          respawn=name in opts.respawn, respawn_delay=opts.respawn_delay))
    return nodes


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="paper_3prrr.yaml",
                              description="scenario parameter file: a name in config/scenarios or an absolute path"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="ROS namespace of the node set (e.g. r1; empty = root); /clock, /tf, "
                                          "/tf_static and /diagnostics are remapped under it"),
        OpaqueFunction(function=_nodes),
    ])
