"""User-facing tools built on the cores (pkm_sim, pkm_planner, pkm_control) and pkm_ros.

- :mod:`.cli`: the ``pkm`` command (launch, topic, disturb, sim, param, bag, experiment,
  sweep): stand-ins for ros2cli verbs that are not on PyPI; the bags are real rosbag2
  bags (:mod:`.bag`), the launch starts the real node processes (:mod:`.launch`).
- :mod:`.experiment`: the paper's experiment (``make demo``).
- :mod:`.sweep`: design studies on Dask (``pkm sweep``).
"""
