# Kinematic condition of the mechanism at one instant (published by the simulator node).
# All measures are unit-free unless stated; see docs/model.md.

uint8 CLASS_REGULAR = 0        # away from both singularity types
uint8 CLASS_NEAR_TYPE_1 = 1    # type-I indicator below its threshold (B close to losing rank)
uint8 CLASS_NEAR_TYPE_2 = 2    # type-II margin below its threshold (loss of rigidity; checked first)

std_msgs/Header header         # stamp: sim time of the state (s); frame_id: the base frame
float64 det_a_normalized       # det(A) / (l3^3 h), signed, unit-free (A of eq. 7); 0 at a type-II singularity
float64 type2_margin           # unit-free type-II margin (|det_a_normalized| or sigma_min of normalised A, see type2_measure)
string type2_measure           # "det" or "sigma": which measure type2_margin is
float64 type1_indicator        # unit-free, from the rank of B: the smallest norm of a chain row of B normalised; 0 at a type-I singularity
float64[] singular_values_j    # singular values of J = A^-1 B over the moving actuators, descending; mixed units (m/rad, rad/m, ...); empty if A is singular
uint8 classification           # CLASS_REGULAR, CLASS_NEAR_TYPE_1 or CLASS_NEAR_TYPE_2
float64 type2_threshold        # unit-free threshold used for CLASS_NEAR_TYPE_2
float64 type1_threshold        # unit-free threshold used for CLASS_NEAR_TYPE_1
float64 constraint_residual    # m, max |g(q)| of the loop (and slider lock) constraints
float64 velocity_residual      # m/s, max |G qd|
float64[] zeta                 # m, slider positions zeta_1..3 from mid-stroke (0 for locked chains)
