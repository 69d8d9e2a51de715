"""Reading a bag back: every message deserialized, a summary like ``ros2 bag info``, the counts per topic."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

from .folders import check_bag_folder, damaged
from .message_types import typestore

__all__ = ["read_bag", "bag_info", "topic_counts"]


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict[str, list[tuple[int, Any]]]:
    """Every message of the bag, deserialized: topic -> [(timestamp ns, message)], in bag order."""
    from rosbags.rosbag2 import Reader

    store = typestore()
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in set(topics)]
        for conn, ts, raw in reader.messages(connections=conns):
            out.setdefault(conn.topic, []).append((ts, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def bag_info(path: str | Path) -> str:
    """A summary like ``ros2 bag info``: storage, duration, counts and types per topic.

    Not a bag, or a damaged one: :class:`~.folders.BagError` (one line).
    """
    from rosbags.rosbag2 import Reader

    check_bag_folder(Path(path))
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # rosbags' errors for a truncated or foreign file
        raise damaged(Path(path), exc) from exc
    try:
        dur = reader.duration * 1e-9 if reader.message_count else 0.0
        import yaml

        meta = yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        files = [Path(path) / f for f in meta.get("relative_file_paths", [])]
        lines = [
            f"Files:             {', '.join(f.name for f in files)}",
            f"Bag size:          {sum(f.stat().st_size for f in files if f.exists()) / 1e6:.2f} MB",
            f"Storage id:        {meta.get('storage_identifier', '?')}",
            f"Version:           {meta.get('version', '?')}",
            f"Duration:          {dur:.6f} s (sim time)",
            f"Start:             {reader.start_time * 1e-9 if reader.message_count else 0.0:.6f} s",
            f"End:               {reader.end_time * 1e-9 if reader.message_count else 0.0:.6f} s",
            f"Messages:          {reader.message_count}",
            "Topic information:",
        ]
        for c in sorted(reader.connections, key=lambda c: c.topic):
            lines.append(f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | "
                         f"Serialization Format: {c.ext.serialization_format}")
    finally:
        reader.close()
    return "\n".join(lines)


def topic_counts(path: str | Path) -> dict[str, int]:
    """Messages per topic in a bag."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return {c.topic: c.msgcount for c in reader.connections}
