"""rosbag2 bags of the node set (MCAP storage, written with ``rosbags`` from raw CDR): the
recorder (:mod:`.recorder`, batched by :mod:`.mcap_append`, scheduled by
:mod:`.thread_priorities`), the topics it takes (:mod:`.topics`), the message types of a bag
(:mod:`.message_types`), reading one back (:mod:`.read`), bag folders and their errors
(:mod:`.folders`) and ``pkm bag reindex`` (:mod:`.reindex`).
"""
from .folders import BagError, check_new_bag
from .message_types import import_type, pkm_msgs_definitions, typestore
from .read import bag_info, read_bag, topic_counts
from .recorder import Recorder
from .reindex import reindex
from .thread_priorities import REALTIME_RECORDER_NICE, lower_thread_priorities, restore_thread_priorities
from .topics import default_topics

__all__ = ["BagError", "check_new_bag", "import_type", "pkm_msgs_definitions", "typestore", "bag_info", "read_bag",
           "topic_counts", "Recorder", "reindex", "REALTIME_RECORDER_NICE", "lower_thread_priorities",
           "restore_thread_priorities", "default_topics"]
