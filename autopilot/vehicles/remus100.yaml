# A REMUS-100-class finned torpedo: one propeller for surge, four stern fins (two rudders, two
# elevators) for the pitch and yaw moments, whose lift grows with the speed squared. Prestero's
# coefficient set (MIT/WHOI MSc thesis, 2001; his Tables A.3-C.10 as transcribed), mapped onto the
# diagonal 5-DOF model at the nominal speed. Sign convention: Prestero's (a positive elevator
# deflection lifts the tail: nose down; a positive rudder deflection yaws to port).
# Every value, its source and how it is derived: docs/vehicles/remus100.md. SI units throughout.
name: remus100
description: "REMUS 100 class torpedo (Prestero 2001): 1.33 m, propeller and four stern fins"

# What the autopilot believes. m11 = m - X_udot, m22 = m33 = m - Y_vdot, m55 = I_yy - M_qdot
# (m = 30.48 kg, X_udot = -0.93 kg, Y_vdot = Z_wdot = -35.5 kg, I_yy = 3.45, M_qdot = -4.88 kg m^2);
# d11 = sqrt(X_prop |X_u|u||) = sqrt(3.86 * 1.62): the secant of the quadratic drag at the speed
# Prestero's thrust holds (1.544 m/s), so the linear model cruises where the real one does;
# d22 = d33 = -Y_uv u0, d55 = d66 = -M_uq u0 at u0 = 1.5 m/s; G = z_g W = 0.0196 * 299.
nominal:
  m11: 31.41
  m22: 65.98
  m33: 65.98
  m55: 8.33
  m66: 8.33
  d11: 2.5007
  d22: 42.9
  d33: 42.9
  d55: 3.0
  d66: 3.0
  G: 5.86

# The simulated truth: the same set (a campaign perturbs it).
plant:
  m11: 31.41
  m22: 65.98
  m33: 65.98
  m55: 8.33
  m66: 8.33
  d11: 2.5007
  d22: 42.9
  d33: 42.9
  d55: 3.0
  d66: 3.0
  G: 5.86

# The true plant's fins, servos, propeller and buoyancy (autopilot/core/plant_actuators.py).
plant_actuators:
  water_density_kgpm3: 1030.0      # Prestero / DSTO
  # Per fin of a pair: S_fin 6.65e-3 m^2; C_La = M_uuds / (rho S_fin x_fin) = 6.15 / (1030 * 6.65e-3
  # * 0.638) = 1.407 /rad, which gives back Prestero's Z_uuds = 9.64 kg/(m rad) and M_uuds = 6.15
  # kg/rad per pair (Table C.10); x_fin = -M_uuds / Z_uuds = -0.638 m. Travel +-15 deg (PVS, MSS 2024).
  fins:
    - {name: rudder_upper, x_m: -0.638, lift_direction: [0, 1, 0], area_m2: 0.00665, lift_slope_per_rad: 1.407, max_angle_rad: 0.2618}
    - {name: rudder_lower, x_m: -0.638, lift_direction: [0, 1, 0], area_m2: 0.00665, lift_slope_per_rad: 1.407, max_angle_rad: 0.2618}
    - {name: elevator_port, x_m: -0.638, lift_direction: [0, 0, -1], area_m2: 0.00665, lift_slope_per_rad: 1.407, max_angle_rad: 0.2618}
    - {name: elevator_starboard, x_m: -0.638, lift_direction: [0, 0, -1], area_m2: 0.00665, lift_slope_per_rad: 1.407, max_angle_rad: 0.2618}
  stall_angle_rad: 0.17            # MBARI LRAUV fin stall (a different vehicle: the only published analog)
  stall_sharpness_per_rad: 100.0   # lift within 0.1 % of linear at 0.1 rad, the flat plate's ~1 deg past stall
  normal_coefficient: 0.54         # C_N90 = 1.2 of a flat plate of aspect ratio ~2 (Hoerner) times 1.407 / 3.12,
                                   # the share of the geometric lift slope Prestero's fins make (see the page)
  servo_time_constant_s: 0.1       # PVS remus100.py / actuator.py fin lag
  servo_rate_limit_radps: 0.52     # 30 deg/s: no REMUS figure is published (an inference, see the page)
  thrust_max_n: 10.0               # holds ~2.5 m/s, the top speed, against Prestero's drag 1.62 u^2 (inference)
  # B - W: the transcriptions give +3.3 to +9 N, but on this diagonal model (Munk moment 34.57 kg,
  # none of the body's and fins' lift moment that trims the real hull) 3.3 N alone needs 3.7 N m of
  # fin moment for level flight at 1.5 m/s, more than the fins have: the file flies it trimmed
  # neutral; set it (or draw it in a campaign) to study it. See docs/vehicles/remus100.md.
  net_buoyancy_n: 0.0
  thruster_time_constant_s: 1.0    # the propeller's thrust lag (PVS remus100.py T_n)

# The autopilot's actuators: the propeller and the fins, each fin's lift_coefficient 1/2 rho S C_La
# = 0.5 * 1030 * 6.65e-3 * 1.407 = 4.8186 N/(rad (m/s)^2). The autopilot deflects a fin at most to
# the stall angle (past it the lift falls). Sway and heave weigh 0: the fins' side forces come with
# their moments and the model has no sway or heave actuation to cancel them.
actuators:
  thrusters:
    - {name: propeller, position: [-0.721, 0.0, 0.0], direction: [1.0, 0.0, 0.0], min_thrust: -10.0, max_thrust: 10.0}
  fins:
    - {name: rudder_upper, position: [-0.638, 0.0, 0.0], lift_direction: [0.0, 1.0, 0.0], lift_coefficient: 4.8186, max_angle: 0.17}
    - {name: rudder_lower, position: [-0.638, 0.0, 0.0], lift_direction: [0.0, 1.0, 0.0], lift_coefficient: 4.8186, max_angle: 0.17}
    - {name: elevator_port, position: [-0.638, 0.0, 0.0], lift_direction: [0.0, 0.0, -1.0], lift_coefficient: 4.8186, max_angle: 0.17}
    - {name: elevator_starboard, position: [-0.638, 0.0, 0.0], lift_direction: [0.0, 0.0, -1.0], lift_coefficient: 4.8186, max_angle: 0.17}
  weights: {surge: 1.0, sway: 0.0, heave: 0.0, roll: 10.0, pitch: 1.0, yaw: 1.0}

controller:
  gains: {d0: 0.8, d1: 0.4, d2: 0.4, c1: 2.0, c2: 2.0, rho_u: 5.0, rho_q: 5.0, rho_r: 5.0, gamma_a: 0.001}
  # The actuator-aware levels need the fins' capacity at the measured speed (issue 23, item 3);
  # until then the finned vehicle flies without them.
  actuator_aware: false

guidance:
  cruise_speed_mps: 1.5            # Prestero's nominal speed (S20: ~1.4 m/s cruise)
  min_speed_mps: 0.5               # the fins hold only ~4 deg of pitch against BG at 0.5 m/s
  lookahead_m: 8.0
  r_max_radps: 0.087               # 5 deg/s, the MSS REMUS heading reference model's limit
  theta_max_rad: 0.35
  loiter_radius_m: 20.0
  turn_radius_m: 17.5              # cruise speed over r_max

scenario_speed_mps: 1.5

limits:
  max_depth_m: 100.0               # REMUS 100's depth rating
  max_pitch_rad: 0.8
