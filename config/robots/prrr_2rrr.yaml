# PRRR+2RRR
# Geometry: paper Table 1; inertia: paper Table 2 (SI units, radians).
# Conventions: ../../docs/model.md (the "+pi/2" variant of eqs. 2, 6, 16).
name: prrr_2rrr
description: "PRRR+2RRR: one redundant slider (chain 1)"
geometry:
  h: 0.0597            # m, platform centre to each C_i
  a: 0.2598            # m, base centre to the middle of each linear actuator
  l2: 0.191            # m, link A_i B_i
  l3: 0.232            # m, link B_i C_i
  gamma: [-3.141592653589793, 1.0471975511965976, -1.0471975511965976]  # rad, actuator directions (-180, 60, -60 deg)
inertia:
  slider_mass: 0.6     # kg, m_i1: point mass at A_i (carriage + rotary actuator), translates only
  link2_mass: 0.16     # kg, m_i2: uniform rod A_i B_i (I = m l2^2 / 12 about its centre)
  link3_mass: 0.13     # kg, m_i3: uniform rod B_i C_i (I = m l3^2 / 12 about its centre)
  platform_mass: 0.25  # kg, m_n
  platform_inertia: 0.002  # kg m^2, I_n about the platform centre
chains:
  prismatic_active: [true, false, false]   # per chain: true = active slider zeta_i, false = locked at zeta_i = 0
  stroke: 0.2492       # m, zeta_max: zeta_i in [-stroke/2, +stroke/2] (zeta = 0 is mid-stroke)
  default_branches: [1, 1, 1]  # sign in front of the square root of eq. 4 (working mode)
actuators:
  # Safety clamps, not motor models (the paper models no saturation): about 70x the
  # inverse-dynamics peaks of the paper's path on the 3PRRR (1.43 N m, 8.8 N), so the
  # redundant robots never reach them while a diverging 3RRR stays bounded.
  rotary_effort_limit: 100.0   # N m, |tau_theta_i| <= this
  linear_effort_limit: 1000.0  # N, |f_zeta_i| <= this
