"""The message types of the bags: the rosbags typestore (the ROS 2 types of ``rosbags`` plus the
pkm_msgs definitions registered from their ``.msg`` text) and a type name's Python class.
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Any

__all__ = ["pkm_msgs_definitions", "typestore", "import_type"]


def _msg_dirs() -> list[Path]:
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory

        dirs.append(Path(get_package_share_directory("pkm_msgs")) / "msg")
    except Exception:  # noqa: BLE001 - not in an ament index: fall back below
        pass
    dirs.append(Path(sys.prefix) / "share" / "pkm_msgs" / "msg")
    dirs.append(Path(__file__).resolve().parents[2] / "msgs" / "msg")
    return [d for d in dirs if d.is_dir()]


def pkm_msgs_definitions() -> dict[str, str]:
    """'pkm_msgs/msg/Name' -> .msg text, from the installed package (or the source tree); and the
    message types of each action's topics ('pkm_msgs/action/Name_Goal', '_Result', '_Feedback',
    '_FeedbackMessage'), from its .action text, as rosidl derives them."""
    for d in _msg_dirs():
        files = sorted(d.glob("*.msg"))
        if files:
            out = {f"pkm_msgs/msg/{f.stem}": f.read_text() for f in files}
            for f in sorted((d.parent / "action").glob("*.action")):
                out.update(_action_definitions(f.stem, f.read_text(), {p.stem for p in files}))
            return out
    raise FileNotFoundError("pkm_msgs .msg files not found (looked in the ament index, <prefix>/share and msgs/msg)")


def _action_definitions(name: str, text: str, local: set[str]) -> dict[str, str]:
    """The goal, result and feedback messages of an .action and its feedback topic's message
    (goal id and feedback), the package's own types named in full."""
    def full(section: str) -> str:
        lines = []
        for line in section.splitlines():
            head = line.split()[0].split("[", 1)[0] if line.split() else ""
            lines.append(line.replace(head, f"pkm_msgs/msg/{head}", 1) if head in local else line)
        return "\n".join(lines)

    goal, result, feedback = (full(x) for x in text.split("\n---\n"))
    base = f"pkm_msgs/action/{name}"
    return {f"{base}_Goal": goal, f"{base}_Result": result, f"{base}_Feedback": feedback,
            f"{base}_FeedbackMessage": f"unique_identifier_msgs/UUID goal_id\n{base}_Feedback feedback\n"}


def typestore() -> Any:
    """The rosbags typestore: ROS 2 (Kilted if known, else Jazzy) plus pkm_msgs."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(getattr(Stores, "ROS2_KILTED", Stores.ROS2_JAZZY))
    types: dict[str, Any] = {}
    for name, text in pkm_msgs_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def import_type(type_name: str) -> Any:
    """'pkg/msg/Type' (or 'pkg/Type') -> the Python message class; an action's topic types too
    ('pkg/action/Name_FeedbackMessage', '_Goal', '_Result', '_Feedback': rosidl puts them on the
    action class, ``Name.Impl.FeedbackMessage``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    pkg, kind, name = parts
    mod = importlib.import_module(f"{pkg}.{kind}")
    if kind == "action" and not hasattr(mod, name) and "_" in name:
        action, part = name.rsplit("_", 1)
        cls = getattr(mod, action)
        return getattr(cls, part) if part in ("Goal", "Result", "Feedback") else getattr(cls.Impl, part)
    return getattr(mod, name)
