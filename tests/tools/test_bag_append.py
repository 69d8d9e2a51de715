"""The recorder's batched MCAP writing (pkm_tools.bag.mcap_append.McapAppender) against rosbags' own
``Writer.write``: the same messages give the same file, byte for byte, across chunk boundaries,
and the independent ``mcap`` reader gets every message back in order with its log time."""
from __future__ import annotations

import random

from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin, Writer

from pkm_tools.bag import typestore
from pkm_tools.bag.mcap_append import McapAppender

TOPICS = {"/clock": "rosgraph_msgs/msg/Clock", "/joint_states": "sensor_msgs/msg/JointState",
          "/pkm/kinematic_state": "pkm_msgs/msg/KinematicState", "/tf_static": "tf2_msgs/msg/TFMessage"}


def _messages(n: int) -> list[tuple[str, int, bytes]]:
    """(topic, timestamp, payload): sizes and topics mixed, time not always increasing (a reset)."""
    rng = random.Random(13)
    names, out, t = list(TOPICS), [], 0
    for k in range(n):
        t = 0 if k == n // 2 else t + rng.choice((0, 200_000))
        out.append((rng.choice(names), t, bytes(rng.getrandbits(8) for _ in range(rng.choice((12, 300, 1500))))))
    return out


def _write(path, msgs, batched: bool) -> None:
    store = typestore()
    w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns = {t: w.add_connection(t, ty, typestore=store) for t, ty in TOPICS.items()}
    if batched:
        assert McapAppender.usable(w)
        app = McapAppender(w)
        for i in range(0, len(msgs), 97):  # batches of odd sizes, some straddling a chunk's end
            app.write([(conns[t].id, ts, d) for t, ts, d in msgs[i:i + 97]])
    else:
        for t, ts, d in msgs:
            w.write(conns[t], ts, d)
    w.close()


def test_batched_append_writes_the_bytes_of_rosbags_writer(tmp_path):
    msgs = _messages(3000)  # ~1.8 MB: two chunks
    ref, fast = tmp_path / "ref" / "bag", tmp_path / "fast" / "bag"  # same name: the metadata holds it
    _write(ref, msgs, batched=False)
    _write(fast, msgs, batched=True)
    assert len((ref / "bag.mcap").read_bytes()) > 2**20
    assert (fast / "bag.mcap").read_bytes() == (ref / "bag.mcap").read_bytes()
    assert (fast / "metadata.yaml").read_text() == (ref / "metadata.yaml").read_text()
    with open(fast / "bag.mcap", "rb") as f:
        reader = make_reader(f)
        assert len(list(reader.iter_attachments())) == 0
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) >= 2
        got = [(ch.topic, m.log_time, m.data) for _, ch, m in reader.iter_messages(log_time_order=False)]
    assert got == msgs
