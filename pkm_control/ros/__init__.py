"""The controller's ROS adapter: the node (:mod:`.node`) and its parameter table (:mod:`.parameters`)."""
