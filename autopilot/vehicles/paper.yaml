# The paper's vehicle (Rezazadegan et al., Ocean Engineering 107, 2015, Table A1 and eq. 37): a
# 5.56 m AUV with a stern main thruster and vertical and lateral thruster pairs. The default vehicle:
# these values are exactly the built-in defaults (VehicleParams(), default_layout(), ControllerGains()),
# so every paper figure and golden trace is the same with or without `--vehicle paper`.
# Page: docs/vehicles/paper.md. SI units throughout.
name: paper
description: "Rezazadegan et al. (2015) AUV: 5.56 m, thrusters for surge, pitch and yaw"

# What the autopilot believes (Table A1): the reference generator, the projection boxes and the
# initial estimates are built on it.
nominal:
  m11: 1116.0    # surge mass incl. added mass [kg]
  m22: 2133.0    # sway [kg]
  m33: 2133.0    # heave [kg]
  m55: 4061.0    # pitch inertia incl. added inertia [kg m^2]
  m66: 4061.0    # yaw [kg m^2]
  d11: 25.5      # linear surge damping [kg/s]
  d22: 138.0     # [kg/s]
  d33: 138.0     # [kg/s]
  d55: 490.0     # [kg m^2/s]
  d66: 490.0     # [kg m^2/s]
  G: 69.42       # pitch restoring moment rho g nabla GM_L [N m] (eq. 37)

# The simulated truth: the paper's plant is its nominal model.
plant:
  m11: 1116.0
  m22: 2133.0
  m33: 2133.0
  m55: 4061.0
  m66: 4061.0
  d11: 25.5
  d22: 138.0
  d33: 138.0
  d55: 490.0
  d66: 490.0
  G: 69.42

# The true plant's actuators beyond ideal forces: none (thrusters act as commanded forces; no fins,
# no thrust limit in the plant, neutral buoyancy).
plant_actuators: {}

# The autopilot's actuator layout and limits (autopilot/core/allocation.py: default_layout()).
actuators:
  thrusters:
    - {name: main, position: [-2.78, 0.0, 0.0], direction: [1.0, 0.0, 0.0], min_thrust: -12000.0, max_thrust: 12000.0}
    - {name: bow_vertical, position: [2.3, 0.0, 0.0], direction: [0.0, 0.0, 1.0], min_thrust: -2000.0, max_thrust: 2000.0}
    - {name: stern_vertical, position: [-2.3, 0.0, 0.0], direction: [0.0, 0.0, 1.0], min_thrust: -2000.0, max_thrust: 2000.0}
    - {name: bow_lateral, position: [2.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0], min_thrust: -4000.0, max_thrust: 4000.0}
    - {name: stern_lateral, position: [-2.0, 0.0, 0.0], direction: [0.0, 1.0, 0.0], min_thrust: -4000.0, max_thrust: 4000.0}

# The controller's vehicle-dependent gains (spec F; the paper's values). d0 and d1 are not set here:
# each tool keeps its own (the harness and campaigns the paper's 0.8 m/s and 0.4; the daemon's
# default config ships 2.4 m/s and 0.6, chosen by the shipped controller's robustness study), so
# `vehicle: paper` in a daemon config does not undo them.
controller:
  gains: {d2: 0.4, c1: 2.0, c2: 2.0, rho_u: 5.0, rho_q: 5.0, rho_r: 5.0, gamma_a: 0.001}

# Waypoint guidance speeds and turns that suit the vehicle (the daemon's GUI_* defaults).
guidance:
  cruise_speed_mps: 1.5
  min_speed_mps: 0.3
  lookahead_m: 8.0
  r_max_radps: 0.12
  theta_max_rad: 0.35
  loiter_radius_m: 15.0
  turn_radius_m: 12.5

# The speed the commanded scenarios (line, helix, depth_step, ...) fly on this vehicle; null: each
# scenario's own (2 m/s for the paper's spec H runs).
scenario_speed_mps: null

# The daemon's flight limits.
limits:
  max_depth_m: 100.0
  max_pitch_rad: 0.8
