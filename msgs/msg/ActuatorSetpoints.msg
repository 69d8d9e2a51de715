# Planned motion of the six actuators at one instant (published by the planner node).
#
# Actuator order (paper eq. 8): theta_1 theta_2 theta_3 zeta_1 zeta_2 zeta_3, as
# listed in `name`.  theta_i are absolute angles of the rotary actuators (rad),
# zeta_i the positions of the linear actuators from mid-stroke (m).  In lockstep the
# controller uses the setpoint whose stamp equals the stamp of the measured state.

uint8 STATUS_OK = 0        # planned pose reachable; every field is the plan at header.stamp
uint8 STATUS_HOLDING = 1   # planned pose unreachable (or type-I singular): the last valid
                           # position is held with zero velocity and acceleration

std_msgs/Header header     # stamp: the sim time this setpoint is for (s); frame_id unused
uint8 status               # STATUS_OK or STATUS_HOLDING
string[] name              # actuator names in actuator order: theta_1 ... zeta_3
float64[] position         # rad for theta_i, m for zeta_i
float64[] velocity         # rad/s for theta_i, m/s for zeta_i
float64[] acceleration     # rad/s^2 for theta_i, m/s^2 for zeta_i
float64[] q                # planned coordinates q (eq. 14, 12 entries): zeta_i m, theta_i and beta_i rad, x, y m, alpha rad
float64[] qd               # dq/dt (m/s, rad/s), 12 entries, for the inverse-dynamics feed-forward
float64[] qdd              # d^2q/dt^2 (m/s^2, rad/s^2), 12 entries
