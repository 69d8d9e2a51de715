# What the controller did for one measured state (published by the controller node).
# Per-actuator arrays in actuator order (eq. 8), as listed in `name`: theta_i in rad
# (efforts N m), zeta_i in m (efforts N).

std_msgs/Header header         # stamp: sim time of the measured state this answers (s)
builtin_interfaces/Time setpoint_stamp   # stamp of the setpoint used (equal to header.stamp in lockstep)
uint8 setpoint_status          # status of that setpoint (ActuatorSetpoints.STATUS_*)
string[] name                  # actuator names: theta_1 ... zeta_3
float64[] setpoint             # rad | m, planned actuator position
float64[] measured             # rad | m, measured actuator position
float64[] error                # rad | m, setpoint - measured (angles wrapped to (-pi, pi])
float64[] p_term               # N m | N, proportional term
float64[] i_term               # N m | N, integral term
float64[] d_term               # N m | N, derivative term
float64[] feedforward          # N m | N, inverse-dynamics feed-forward (0 when off)
float64[] output               # N m | N, effort sent (after saturation)
bool[] saturated               # true where the output was clamped (anti-windup active)
bool feedforward_ok            # false when the feed-forward could not be computed (then 0)
