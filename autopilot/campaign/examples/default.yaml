# The default campaign (auv-campaign run --out runs/campaign): 40 runs of the paper scenario,
# 60 s each, with everything the autopilot cannot know drawn at random: initial estimates from
# 40 % to 200 % of the truth, a true plant 20 % off the nominal model in mass and damping, an
# ocean current up to 0.3 m/s in any direction, a start up to 10 m off and 45 deg off heading,
# and the default DVL/INS navigation errors. About a minute on 2 cores.
name: default
description: paper scenario, 60 s, estimates 0.4-2.0, plant +-20 %, currents to 0.3 m/s, offsets, nav errors
runs: 40
seed: 1
scenario: paper
duration_s: 60
rate_hz: 100
nav_model: default
controller:
  kind: saturated
  actuator_aware: auto
inputs:
  estimate_factor: {uniform: [0.4, 2.0]}
  plant_factors:
    m11: {uniform: [0.8, 1.2]}
    m55: {uniform: [0.8, 1.2]}
    m66: {uniform: [0.8, 1.2]}
    d11: {uniform: [0.8, 1.2]}
    d66: {uniform: [0.8, 1.2]}
  current_speed_mps: {uniform: [0.0, 0.3]}
  current_direction_deg: {uniform: [0.0, 360.0]}
  offset_north_m: {uniform: [-10.0, 10.0]}
  offset_east_m: {uniform: [-10.0, 10.0]}
  heading_error_deg: {uniform: [-45.0, 45.0]}
  actuator_limits: true
