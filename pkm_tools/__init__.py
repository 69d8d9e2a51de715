"""User-facing tools built on the cores (pkm_sim, pkm_planner, pkm_control) and pkm_ros.

- :mod:`.cli`: the ``pkm`` command, one module a verb (launch, move, topic, disturb, sim, param,
  bag; experiment and sweep hand over to their own parsers): stand-ins for ros2cli verbs that
  are not on PyPI.
- :mod:`.launch`: the node set as processes (``pkm launch``; launch/pkm.launch.py shares its
  node set and scenario resolver).
- :mod:`.bag`: real rosbag2 bags (the recorder, reading back, ``pkm bag reindex``).
- :mod:`.experiment`: the paper's experiment (``make demo``).
- :mod:`.sweep`: design studies on Dask (``pkm sweep``).
- :mod:`.node_parameters` (the nodes' parameter tables by name), :mod:`.ros_doc` (those tables
  in docs/ros.md), :mod:`.kinematic_report` (``python -m pkm_tools.kinematic_report``).
"""
