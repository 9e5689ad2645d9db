# Issue 19's robustness study of the controller the daemon ships (autopilot/daemon/default_config.yaml):
# the navigation pre-filter and its kinematic current estimate, current compensation, actuator-aware
# levels with the adaptation freeze and the steering priority. 10,000 runs of 200 s of the paper
# scenario over the envelope of robustness_10k.yaml (estimates 0.4-2.0x, currents 0-0.3 m/s from any
# direction, offsets up to 30 m, heading errors up to 180 deg, actuator limits on), and beyond it:
# a true plant whose masses are 0.8-1.25x and damping 0.7-1.4x the nominal, the default navigation
# errors, thruster dynamics, and a current that varies slowly about its drawn mean.
#   auv-campaign run autopilot/campaign/examples/robustness_shipped_10k.yaml --out runs/shipped-10k
# Converged: within 0.3 m of the reference on the true state from the last 20 % of the run on, and
# within 1 m by 150 s. Why 0.3 m: the default navigation solution's position error is about 0.09 m
# rms (the rows' nav_position_error_rms_m), with a slow Gauss-Markov part the controller cannot see
# (it follows the navigation, not the truth); 0.3 m is about 3.5 of those sigmas, so a run that is
# within it is tracking as well as its sensors allow, and one outside it is the controller's.
name: robustness-shipped-10k
description: the shipped controller; paper envelope plus plant 0.8-1.25x mass / 0.7-1.4x damping, default nav errors, thruster lag, varying current
runs: 10000
seed: 19
scenario: paper
duration_s: 200
rate_hz: 100
chunk_size: 50
nav_model: default
thrusters: {time_constant_s: 0.1, rate_limit: [0.0, 0.0, 0.0]}
current_variation: {period_s: 600.0, speed_amplitude_fraction: 0.2, direction_amplitude_deg: 20.0}
converged_below_m: 0.3
converged_within_1m_by_s: 150
controller:
  kind: saturated
  current_compensation: true
  actuator_aware: on
  gains:
    d0: 2.4                   # the daemon's (default_config.yaml; the paper's 0.8 / 0.4)
    d1: 0.6
    nav_filter_bw: 4.0
    actuator_lag_s: 0.1       # the pre-filter models the thrusters' lag (as the daemon's config states it)
inputs:
  estimate_factor: {uniform: [0.4, 2.0]}
  current_speed_mps: {uniform: [0.0, 0.3]}
  current_direction_deg: {uniform: [0.0, 360.0]}
  offset_north_m: {uniform: [-30.0, 30.0]}
  offset_east_m: {uniform: [-30.0, 30.0]}
  heading_error_deg: {uniform: [-180.0, 180.0]}
  plant_factors:
    m11: {uniform: [0.8, 1.25]}
    m22: {uniform: [0.8, 1.25]}
    m33: {uniform: [0.8, 1.25]}
    m55: {uniform: [0.8, 1.25]}
    m66: {uniform: [0.8, 1.25]}
    d11: {uniform: [0.7, 1.4]}
    d22: {uniform: [0.7, 1.4]}
    d33: {uniform: [0.7, 1.4]}
    d55: {uniform: [0.7, 1.4]}
    d66: {uniform: [0.7, 1.4]}
  actuator_limits: true
