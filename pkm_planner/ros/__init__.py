"""The planner's ROS adapter: the node (:mod:`.node`), its goal interfaces (:mod:`.move_to`)
and its parameter table (:mod:`.parameters`)."""
