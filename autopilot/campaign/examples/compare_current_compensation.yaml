# One half of a comparison: the same draws flown by the current-compensating controller.
# Fly both and compare them run by run (same seed, same inputs -> run N saw the same world):
#   auv-campaign run autopilot/campaign/examples/robustness_10k.yaml --runs 200 --out runs/paper
#   auv-campaign run autopilot/campaign/examples/compare_current_compensation.yaml --out runs/compensated
#   auv-campaign compare runs/paper runs/compensated
name: current-compensation
description: as robustness_10k.yaml (first 200 runs) with the ocean-current estimate in the controller
runs: 200
seed: 10
scenario: paper
duration_s: 200
rate_hz: 100
chunk_size: 25
controller:
  kind: saturated
  actuator_aware: off
  current_compensation: true
inputs:
  estimate_factor: {uniform: [0.4, 2.0]}
  current_speed_mps: {uniform: [0.0, 0.3]}
  current_direction_deg: {uniform: [0.0, 360.0]}
  offset_north_m: {uniform: [-30.0, 30.0]}
  offset_east_m: {uniform: [-30.0, 30.0]}
  heading_error_deg: {uniform: [-180.0, 180.0]}
  actuator_limits: true
