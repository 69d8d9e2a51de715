"""The simulator node and its ROS glue: the parameter table (:mod:`.parameters`)."""
