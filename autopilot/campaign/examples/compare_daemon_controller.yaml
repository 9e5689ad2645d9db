# One half of a comparison: the first 200 draws of robustness_10k.yaml flown by the controller as
# the daemon ships it (autopilot/daemon/default_config.yaml): the navigation pre-filter's kinematic
# current estimate, actuator-aware saturation levels with the adaptation freeze and the steering
# priority. Same seed, same inputs -> run N saw the same world in both campaigns:
#   auv-campaign run autopilot/campaign/examples/robustness_10k.yaml --runs 200 --out runs/paper
#   auv-campaign run autopilot/campaign/examples/compare_daemon_controller.yaml --out runs/daemon
#   auv-campaign compare runs/paper runs/daemon
# These runs leave the batched simulator (the pre-filter is not in its kernels): about 5 minutes
# on 2 cores.
name: daemon-controller
description: as robustness_10k.yaml (first 200 runs) with the controller the daemon ships
runs: 200
seed: 10
scenario: paper
duration_s: 200
rate_hz: 100
chunk_size: 10
controller:
  kind: saturated
  actuator_aware: on
  current_compensation: true
  gains:
    nav_filter_bw: 4.0
inputs:
  estimate_factor: {uniform: [0.4, 2.0]}
  current_speed_mps: {uniform: [0.0, 0.3]}
  current_direction_deg: {uniform: [0.0, 360.0]}
  offset_north_m: {uniform: [-30.0, 30.0]}
  offset_east_m: {uniform: [-30.0, 30.0]}
  heading_error_deg: {uniform: [-180.0, 180.0]}
  actuator_limits: true
