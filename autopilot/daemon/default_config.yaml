# AUV autopilot daemon configuration. SI units throughout (m, s, rad, N, N m, kg).
# This file ships with the package and is the default (`auv-autopilot` with no --config).
# Every key is optional unless marked; an unknown key or a bad value is refused at start with the
# key and the reason. Command-line overrides: --mavlink, --can-interface, --can-channel, --state-dir.

# Nominal vehicle parameters: what the autopilot believes (Table A1 of Rezazadegan et al. 2015).
# The reference generator runs on them and the projection boxes are built around them.
vehicle:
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
  G: 69.42       # pitch restoring moment rho g nabla GM_L [N m]

controller:
  kind: saturated          # saturated (paper part 2) | unsaturated (part 1) | pid (the baseline, docs/pid.md)
  estimate_factor: 0.4     # initial parameter estimates as a fraction of the nominal values
  # Beyond the paper (docs/controller-current.md; measured with auv-bench ocean, README):
  current_compensation: true  # a current estimate in the design: 0.3 m/s leaves ~1 cm, not 0.3-0.6 m
  actuator_aware: true     # part-2 levels from the actuator capacity; no adaptation while saturated;
                           # brakes while a saturated yaw/pitch axis loses to the Munk moment (no spin-out)
  gains:                   # also MAVLink parameters CTL_*; a value set over MAVLink persists and wins
    d0: 2.4                # surge virtual control's reach [m/s] (paper 0.8): how fast a vehicle far behind
                           # closes on its reference (issue 19's robustness study: 0.8 left 1.5 % of the
                           # runs more than 1 m off at 150 s)
    d1: 0.6                # horizontal approach: at most asin(d1) = 37 deg onto the path (paper 0.4: 24 deg)
    d2: 0.4
    c1: 2.0
    c2: 2.0
    rho_u: 5.0
    rho_q: 5.0
    rho_r: 5.0
    gamma_a: 0.001
    current_gain: 0.05     # current estimate without the pre-filter: Vh' = current_gain (p - pd) / (1 + |p - pd|^2)
                           # [m^2/s^2]
    current_gain_filtered: 0.0  # the same with the pre-filter on; 0: its kinematic current alone (the paper's
                           # settle times unchanged; 0.05 also takes up model errors but settles it 3.6 s sooner)
    current_max_mps: 1.0   # projection radius of the current estimate [m/s]
    nav_filter_bw: 4.0     # navigation pre-filter [1/s]; 0 = off (commands then jitter 20x with DVL/INS noise)
    nav_latency_s: 0.0     # latency of the navigation solution, compensated [s]: set it to your INS's
                           # (10 ms of it at 6 m/s is 6 cm of tracking error); 0 with a latency-free source
    actuator_lag_s: 0.0    # the thrusters' first-order lag [s], which the pre-filter models: set it to your
                           # thrusters' time constant (a 0.1 s lag the filter does not know diverged the pitch
                           # loop in 17 % of the robustness study's draws; known, 0.5 %); 0: commands act at once
    steering_share: 0.3    # steering priority: Munk-moment share of the yaw/pitch capacity before braking
    adapt_deadzone: 0.0    # robust modifications, off: with the filter no estimate drifts (30 min measured)
    adapt_leakage: 0.0

guidance:                  # line-of-sight guidance of the virtual vehicle (GUI_* parameters)
  cruise_speed_mps: 1.5
  min_speed_mps: 0.3
  lookahead_m: 8.0
  r_max_radps: 0.12
  theta_max_rad: 0.35
  loiter_radius_m: 15.0
  turn_radius_m: 12.5       # fly-by turns at waypoints on a circle of at most this (0: every waypoint flown over)
  approach_distance_m: 1.0  # a GUIDED position setpoint is approached this close, then circled (0.1-50 m)
  acceptance_radius_m: 4.0  # default for waypoints that give none

# Actuator layout: omit for the default (stern main thruster, vertical and lateral pairs).
# actuators:
#   thrusters:
#     - {name: main, position: [-2.78, 0, 0], direction: [1, 0, 0], min_thrust: -12000, max_thrust: 12000}
#     ...

loop:
  rate_hz: 100.0           # fixed control rate [Hz], 10..1000
  clock: wall              # wall (vehicle) | lockstep (simulation: time advances with the nav ticks)
  realtime_priority: null  # SCHED_FIFO priority 1..99, or null; refused gracefully if not permitted
  cpu_affinity: null       # list of CPU indices, or null
  overrun_limit: 10        # consecutive overruns that trigger the overrun failsafe
  telemetry_rate_hz: 10.0  # CAN status frame rate
  lockstep_spin_s: 0.0     # lockstep clock only: poll the bus without sleeping this long [s] before
                           # blocking (a spare CPU buys ~0.1 ms less latency per tick); 0..0.1

can:
  interface: socketcan     # any python-can interface: socketcan, socketcand, virtual, ...
  channel: vcan0
  bitrate: 500000
  fd: false
  log: auto                # bus log of every run: auto = <state_dir>/logs/can-<UTC start time>.log;
                           # or a path (.log candump, .asc, .blf); null = no log
  actuator_protocol: dbc   # dbc (this project's command frames) | dronecan (stock DroneCAN ESCs and
                           # servos; nav stays on the DBC frames of the same bus): docs/guides/dronecan.md
  dronecan:                # used with actuator_protocol: dronecan
    node_id: 10            # the autopilot's static DroneCAN node ID, 1-125
    node_name: org.auv.autopilot  # GetNodeInfo name
    fin_rate_hz: 50.0      # ArrayCommand rate [Hz]; RawCommand goes every control tick
    esc_timeout_s: 0.5     # an ESC silent (no esc.Status) this long: failsafe.actuator_fault
    esc_max_errors: 0      # new errors an ESC may report (esc.Status error_count) before the failsafe
    thrusters: null        # per thruster, layout order: {esc_index, reversible, deadband_n, curve:
                           # [[thrust_N, command -1..1], ...]}; null: ESC index = position, reversible
                           # if min_thrust < 0, linear curve over [min_thrust, max_thrust]
    fins: null             # per fin, layout order: {actuator_id}; null: position + 1 (UNITLESS)

logging:
  mcap: auto               # live MCAP flight log (nav, reference, wrench, actuators, estimates, mode,
                           # loop timing, events; Foxglove / PlotJuggler open it): auto =
                           # <state_dir>/logs/flight-<UTC start time>.mcap; or a path; null = none

mavlink:
  connect: udpin:127.0.0.1:14550   # pymavlink connection string
  system_id: 1
  signing_key: null        # path of a 32-byte key file, or null (no signing; auv-autopilot
                           # --new-signing-key PATH writes one)
  gcs_sysids: null         # system IDs that may be ground stations, e.g. [255]; null: any. Only
                           # ground stations (a GCS heartbeat within FS_GCS_TMO) command the vehicle

origin:                    # local NED origin of missions (x north, y east, z depth from here)
  lat_deg: 0.0
  lon_deg: 0.0

limits:
  max_depth_m: 100.0       # deeper than this: refused at upload; exceeded in flight: failsafe
  max_pitch_rad: 0.8       # exceeded in flight: failsafe
  max_mission_items: 1000

failsafe:                  # actions: zero (actuators off; the plant has no net buoyancy: it does
                           # not float up), surface (controlled ascent where it is), hold (loiter),
                           # return (to the nearest rally point, else the origin, at the
                           # surface), continue (only for gcs_lost)
  nav_timeout_s: 0.5
  nav_lost: ascend         # nav stale, invalid or corrupt: ascend = blind ascent (brake, hold a
                           # nose-up pitch by the restoring moment, surge slowly); zero = off
  ascent_pitch_rad: 0.35   # pitch of the blind ascent (at most 0.8 x max_pitch_rad)
  nav_reject_rate_hz: 25.0 # more rejected nav frames per second than this (over 2 s): nav lost,
                           # though valid groups still arrive (a corrupt group costs 2-3 frames)
  gcs_timeout_s: 5.0
  gcs_lost: continue       # an AUV is usually out of contact under water
  setpoint_timeout_s: 1.0
  setpoint_lost: hold
  limit_exceeded: surface  # depth or pitch limit
  controller_error: zero   # the controller refused its input
  overrun: hold
  actuator_fault: surface  # DroneCAN: an ESC silent beyond can.dronecan.esc_timeout_s, reporting
                           # errors, or its node's health ERROR/CRITICAL; the operator is told which ESC
  fence_action: return     # the vehicle left the stored fence (MAVLink FS_FENCE_ACT): return heads
                           # back inside and up; hold or surface would leave it drifting where a
                           # current pushed it

state_dir: null            # where the mission and parameters persist; null: $XDG_STATE_HOME/auv-autopilot

# Optional: a named reference scenario (auv-sim scenarios) flown on mission start instead of the
# waypoint mission; for trials and software-in-the-loop reproduction of the paper.
reference_scenario: null
