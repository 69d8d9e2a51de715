# Progress of the goal the planner is following (published by the planner node on
# pkm/goal_progress every 1 / goal.feedback_rate s of sim time while a goal is active, from a
# goal_pose message or a pkm/move_to goal; the feedback of pkm/move_to).

uint8 PHASE_MOVING = 0         # following the planned move
uint8 PHASE_SETTLING = 1       # the plan has ended: waiting for the measured pose to settle
uint8 PHASE_STOPPING = 2       # canceled: coming to rest

std_msgs/Header header         # stamp: the sim time it describes; frame_id: the planner's frame_id
string goal                    # the goal's label (MoveTo label; "goal_pose" for the topic)
uint8 phase                    # PHASE_MOVING, PHASE_SETTLING or PHASE_STOPPING
float64 progress               # 0..1: planned time elapsed over the planned time of the goal
float64 time_remaining         # s of sim time until the planned end (0 while settling)
float64[] planned_pose         # [x m, y m, alpha rad], the plan at the stamp
float64[] measured_pose        # [x m, y m, alpha rad] of the latest joint_states (empty before one)
float64 position_error         # m, |planned - measured| of (x, y)
float64 orientation_error      # rad, planned - measured alpha
float64 distance_remaining     # m, |goal - measured| of (x, y) (the last pose of the path)
float64 type2_margin           # unit-free, |det A|/(l3^3 h) of the latest joint_states
float64[] zeta                 # m, measured slider positions zeta_1..3 from mid-stroke
