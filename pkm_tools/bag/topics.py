"""The node set's topics as the recorder takes them: which to record (by key or name, in a
namespace) and which are latched (transient local)."""
from __future__ import annotations

from typing import Sequence

__all__ = ["default_topics", "is_latched"]


def default_topics(names: Sequence[str] | None = None, namespace: str = "") -> dict[str, str]:
    """{resolved topic: type} of the node set's topics (all of them, or those of ``names``), as
    the nodes of a set in ``namespace`` name them (:func:`pkm_ros.names.resolve_topic`).

    A name is a key of :data:`~pkm_ros.interfaces.TOPICS` (``joint_states``), its topic as the nodes
    give it (``pkm/setpoints``) or resolved (``/pkm/setpoints``).  Any other: ValueError naming it.
    """
    from pkm_ros.names import resolve_topic
    from pkm_ros.interfaces import TOPICS, topic_types
    from pkm_ros.parameters import nearest_name

    types = topic_types()
    forms = {key: {key, topic, resolve_topic(topic, namespace)} for key, topic in TOPICS.items()}
    unknown = [n for n in (names or ()) if not any(n in f for f in forms.values())]
    if unknown:
        valid = sorted(resolve_topic(t, namespace) for t in TOPICS.values())
        raise ValueError(f"topics: {unknown[0]!r} is not a topic of the node set"
                         f"{nearest_name(unknown[0], [f for fs in forms.values() for f in fs])}; "
                         f"valid: {', '.join(valid)} (or their keys: {', '.join(TOPICS)})")
    return {resolve_topic(TOPICS[key], namespace): types[key] for key, f in forms.items()
            if names is None or f & set(names)}


def is_latched(topic: str) -> bool:
    """Topics published transient local, keep-last 1 (subscribed likewise, to get what came before)."""
    from pkm_ros.interfaces import LATCHED_TOPICS, TOPICS

    return any(topic.rstrip("/").endswith("/" + TOPICS[k].lstrip("/")) for k in LATCHED_TOPICS)
