# The issue-10 robustness study: 10,000 runs of the paper scenario with the paper's controller
# over estimate factors 0.4-2.0, currents 0-0.3 m/s in any direction, start offsets up to 30 m
# and heading errors up to 180 degrees; 200 s each, actuator limits on. Hours on one 2-core
# machine with the scalar in-process simulator; point it at a Dask cluster (--scheduler).
name: robustness-10k
description: paper controller, estimates 0.4-2.0, currents 0-0.3 m/s any direction, offsets to 30 m, heading errors to 180 deg
runs: 10000
seed: 10
scenario: paper
duration_s: 200
rate_hz: 100
chunk_size: 25
controller:
  kind: saturated
  actuator_aware: off         # the paper's controller
inputs:
  estimate_factor: {uniform: [0.4, 2.0]}
  current_speed_mps: {uniform: [0.0, 0.3]}
  current_direction_deg: {uniform: [0.0, 360.0]}
  offset_north_m: {uniform: [-30.0, 30.0]}
  offset_east_m: {uniform: [-30.0, 30.0]}
  heading_error_deg: {uniform: [-180.0, 180.0]}
  actuator_limits: true
