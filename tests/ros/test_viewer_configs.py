"""The shipped RViz config and Foxglove layout parse (YAML / JSON) and name the frames and topics
the nodes really publish (the node's frame_id default, pkm_ros.interfaces.TOPICS, fields that
exist in the message types); setup.py installs both."""
from __future__ import annotations

import json
import re
from pathlib import Path

import yaml

from geometry_msgs.msg import PoseStamped
from pkm_msgs.msg import GoalProgress, KinematicState
from pkm_ros.interfaces import TOPICS, topic_types
from pkm_sim.ros.node import SIMULATOR_PARAMETERS

ROOT = Path(__file__).resolve().parents[2]
FRAME = next(s.default for s in SIMULATOR_PARAMETERS if s.name == "frame_id")
MSG_CLASSES = {"geometry_msgs/msg/PoseStamped": PoseStamped, "pkm_msgs/msg/KinematicState": KinematicState,
               "pkm_msgs/msg/GoalProgress": GoalProgress}


def _displays(cfg):
    return {d["Class"]: d for d in cfg["Visualization Manager"]["Displays"]}


def test_rviz_config_shows_tf_and_the_markers_in_world():
    cfg = yaml.safe_load((ROOT / "config/rviz/pkm.rviz").read_text())
    vm = cfg["Visualization Manager"]
    assert FRAME == "world" and vm["Global Options"]["Fixed Frame"] == FRAME
    d = _displays(cfg)
    assert d["rviz_default_plugins/TF"]["Enabled"] is True
    markers = d["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == "/" + TOPICS["markers"] and markers["Enabled"] is True
    assert markers["Topic"]["Reliability Policy"] == "Reliable"  # the simulator publishes reliable
    assert vm["Views"]["Current"]["Class"] == "rviz_default_plugins/TopDownOrtho"
    # "2D Goal Pose" sends to the planner's goal topic (relative: /goal_pose in the root namespace)
    goal = next(t for t in vm["Tools"] if t["Class"] == "rviz_default_plugins/SetGoal")
    assert goal["Topic"]["Value"] == "/" + TOPICS["goal_pose"]


def _field_exists(cls, path: list[str]) -> bool:
    obj = cls()
    for name in path:
        if not hasattr(obj, name):
            return False
        obj = getattr(obj, name)
    return isinstance(obj, float)


def test_foxglove_layout_names_published_topics_and_fields():
    layout = json.loads((ROOT / "config/foxglove/pkm.json").read_text())
    panels = layout["configById"]
    scene = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert scene["followTf"] == FRAME
    assert scene["topics"] == {"/" + TOPICS["markers"]: {"visible": True}}
    published = {("/" + t if not t.startswith("/") else t): topic_types()[k] for k, t in TOPICS.items()}
    plotted = []
    for k, v in panels.items():
        if not k.startswith("Plot!"):
            continue
        for p in v["paths"]:
            topic, *fields = p["value"].split(".")
            assert topic in published, p["value"]
            assert _field_exists(MSG_CLASSES[published[topic]], fields), p["value"]
            plotted.append(p["value"])
    assert "/pkm/end_effector_pose.pose.position.x" in plotted and "/pkm/kinematic_state.type2_margin" in plotted
    # the publish tool sends poses to the planner's goal topic; the goal's error and margin are plotted live
    assert scene["publish"]["type"] == "pose" and scene["publish"]["poseTopic"] == "/" + TOPICS["goal_pose"]
    assert {"/pkm/goal_progress.position_error", "/pkm/goal_progress.type2_margin"} <= set(plotted)
    # every panel of the arrangement is configured
    tree = json.dumps(layout["layout"])
    assert set(re.findall(r'"([A-Za-z0-9]+![A-Za-z0-9_-]+)"', tree)) == set(panels)


def test_setup_installs_the_viewer_configs():
    text = (ROOT / "setup.py").read_text()
    assert 'glob("config/rviz/*.rviz")' in text and 'glob("config/foxglove/*.json")' in text
