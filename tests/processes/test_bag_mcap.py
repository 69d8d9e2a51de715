"""A bag of ``pkm launch --record`` read back with independent readers: the ``mcap`` and
``mcap-ros2-support`` packages decode every message from the schemas stored in the file
(not the project's rosbags type store); counts agree with metadata.yaml, which carries each
topic's offered QoS in rosbag2's version 9 form; /clock advances by the control period;
/tf and /tf_static hold the frames, the /tf platform equals the pose of the same stamp."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import defaultdict

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ros_helpers import DT_NS

PKM = [sys.executable, "-m", "pkm_tools.cli"]
N_STEPS = 250  # --until 0.05 s at the 0.2 ms period
TF_DECIMATION = 5  # config/simulator.yaml
DYNAMIC = [*(f"carriage_{i}" for i in (1, 2, 3)), *(f"link2_{i}" for i in (1, 2, 3)),
           *(f"link3_{i}" for i in (1, 2, 3)), "platform"]
JOINTS = ["zeta_1", "theta_1", "beta_1", "zeta_2", "theta_2", "beta_2", "zeta_3", "theta_3", "beta_3"]
QOS_KEYS = {"history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"}


def _ns(t) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """(metadata, {topic: [decoded message]}, {topic: schema name}, {topic: message encoding}) of one run."""
    from conftest import claim_domain, processes_in_domain

    tmp = tmp_path_factory.mktemp("mcap")
    bag = tmp / "bag"
    domain = claim_domain()  # this module's own domain (released at the end of the session)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run(PKM + ["launch", "paper_3prrr", "--record", str(bag), "--until", str(N_STEPS * DT_NS * 1e-9),
                              "--log-dir", str(tmp / "logs")], env=env, capture_output=True, text=True, timeout=300,
                       start_new_session=True)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert not processes_in_domain(domain)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    msgs: dict[str, list] = defaultdict(list)
    schemas: dict[str, str] = {}
    encodings: dict[str, str] = {}
    for rel in meta["relative_file_paths"]:
        with open(bag / rel, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for schema, channel, _, decoded in reader.iter_decoded_messages():
                assert schema.encoding == "ros2msg"
                msgs[channel.topic].append(decoded)
                schemas[channel.topic] = schema.name
                encodings[channel.topic] = channel.message_encoding
    return meta, dict(msgs), schemas, encodings


def test_counts_and_types_agree_with_the_metadata(recorded):
    meta, msgs, schemas, encodings = recorded
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    listed = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {"/tf", "/tf_static", "/clock", "/joint_states", "/pkm/end_effector_pose"} <= set(listed)
    for topic, entry in listed.items():
        assert len(msgs.get(topic, [])) == entry["message_count"], topic
        if entry["message_count"]:
            assert schemas[topic] == entry["topic_metadata"]["type"] and encodings[topic] == "cdr", topic
    assert sum(len(v) for v in msgs.values()) == meta["message_count"]
    assert len(msgs["/clock"]) == N_STEPS + 1 and len(msgs["/joint_states"]) == N_STEPS + 1
    assert len(msgs["/tf"]) == N_STEPS // TF_DECIMATION + 1 and len(msgs["/tf_static"]) == 1


def test_metadata_carries_the_offered_qos_profiles(recorded):
    meta = recorded[0]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    for topic, profiles in qos.items():
        assert isinstance(profiles, list) and profiles, topic  # version 9: a list of mappings, not a string
        for p in profiles:
            assert set(p) == QOS_KEYS, (topic, p)
            assert set(p["deadline"]) == {"sec", "nsec"}
    assert [p["durability"] for p in qos["/tf_static"]] == ["transient_local"]
    assert [p["reliability"] for p in qos["/tf_static"]] == ["reliable"]
    for topic in ("/tf", "/joint_states", "/clock"):
        assert [(p["reliability"], p["durability"]) for p in qos[topic]] == [("reliable", "volatile")], topic
    assert len(qos["/diagnostics"]) == 3  # simulator, planner, controller each publish it


def test_clock_joint_states_and_frames_hold_the_run(recorded):
    msgs = recorded[1]
    clock = [_ns(m.clock) for m in msgs["/clock"]]
    assert clock[0] == 0 and all(b - a == DT_NS for a, b in zip(clock, clock[1:]))
    assert all(list(m.name) == JOINTS for m in msgs["/joint_states"])
    joints = {_ns(m.header.stamp): m for m in msgs["/joint_states"]}
    poses = {_ns(m.header.stamp): m.pose for m in msgs["/pkm/end_effector_pose"]}
    (static,) = msgs["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == \
        [("world", f"rail_{i}") for i in (1, 2, 3)]
    stamps = []
    for m in msgs["/tf"]:
        (ns,) = {_ns(t.header.stamp) for t in m.transforms}
        stamps.append(ns)
        assert [(t.header.frame_id, t.child_frame_id) for t in m.transforms] == [("world", c) for c in DYNAMIC]
        tf = {t.child_frame_id: t.transform for t in m.transforms}
        pose = poses[ns]  # the same state, published by another encoder
        plat = tf["platform"]
        assert (plat.translation.x, plat.translation.y, plat.translation.z) == \
            (pose.position.x, pose.position.y, pose.position.z)
        assert (plat.rotation.z, plat.rotation.w) == (pose.orientation.z, pose.orientation.w)
        q = dict(zip(JOINTS, joints[ns].position))
        for i in (1, 2, 3):  # link2_i turned by theta_i, link3_i by beta_i (from joint_states)
            for frame, joint in ((f"link2_{i}", f"theta_{i}"), (f"link3_{i}", f"beta_{i}")):
                r = tf[frame].rotation
                assert (r.x, r.y) == (0.0, 0.0)
                assert (r.z, r.w) == pytest.approx((math.sin(0.5 * q[joint]), math.cos(0.5 * q[joint])), abs=1e-15)
    assert stamps == [k * DT_NS for k in range(0, N_STEPS + 1, TF_DECIMATION)]
