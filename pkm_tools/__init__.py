"""The ``pkm`` command (:mod:`.cli`): launch, topic, disturb, sim, param, bag, experiment.

Stand-ins for ros2cli verbs that are not on PyPI; the bags are real rosbag2 bags
(:mod:`.bag`), the launch starts the real node processes (:mod:`.launch`).
"""
