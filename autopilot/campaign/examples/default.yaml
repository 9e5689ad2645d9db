# The default campaign (auv-campaign run --out runs/campaign): 32 runs of the paper scenario,
# 80 s each, with what the autopilot cannot know drawn at random: initial estimates from 40 % to
# 200 % of the nominal values, a true plant up to 20 % off the nominal model in mass and damping,
# an ocean current up to 0.3 m/s in any direction, a start up to 10 m off and 45 deg off heading,
# white navigation noise (the heading's sigma drawn over two decades), actuator limits on in
# about half of the runs. Flown by the controller the daemon ships (autopilot/daemon/default_config.yaml:
# the navigation pre-filter, current compensation, actuator-aware levels with the freeze and the
# steering priority), and beside it, on the same draws, by the paper's controller (baseline: paper):
# results.parquet and report.html in --out, the paper's in --out/baseline-paper, and compare.html
# with the two side by side.
name: default
description: the shipped controller (and the paper's beside it); paper scenario, 80 s, estimates 0.4-2.0, plant +-20 %, currents to 0.3 m/s, offsets, nav noise
baseline: paper
runs: 32
seed: 1
scenario: paper
duration_s: 80
rate_hz: 100
controller:                   # as the daemon ships it
  kind: saturated
  current_compensation: true
  actuator_aware: auto        # on in the runs with actuator limits
  gains:
    d0: 2.4                   # the daemon's (default_config.yaml; the paper's 0.8 / 0.4)
    d1: 0.6
    nav_filter_bw: 4.0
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
  nav_sigma:                  # white noise per signal [m, rad, m/s, rad/s], as a DVL/INS filter output
    x: 0.002
    y: 0.002
    z: 0.005
    psi: {loguniform: [1.0e-4, 1.0e-2]}
    u: 0.002
    r: 2.0e-4
  actuator_limits: {choice: [true, false]}
