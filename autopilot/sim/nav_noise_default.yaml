# The navigation solution of a vehicle of this class, as the controller gets it (auv-sim --nav-noise default).
#
# Vehicle: 5.6 m, about 1.1 t survey AUV (the paper's), cruising at 2-10 m/s. Its navigation: a
# fibre-optic-gyro INS aided by a Doppler velocity log (DVL) in bottom track and a strain-gauge
# pressure sensor, position reset by long-baseline (LBL) acoustic fixes in the survey area; the INS
# filter publishes the full state at 100 Hz, so the high-rate jitter of each output is the filter's
# (smoothed), not the raw sensor's. What each signal gets, and why:
#
#   x, y   2 mm white jitter of the filter output; a 30 mm correlated error (first-order
#          Gauss-Markov, 60 s): a high-frequency LBL fix is good to 1-3 cm and comes every 5-10 s,
#          between fixes the DVL/INS dead reckoning drifts by ~0.1 % of the 10-20 m travelled
#          (1-2 cm), and the filter pulls it back at each fix, so the error is bounded and slow.
#          One tick (10 ms) of output latency. Unaided, a DVL/INS drifts by 0.05-0.3 % of the distance
#          travelled instead: use a FILE.yaml with a long markov_time_s for that (no controller
#          can remove a navigation drift; it shows one for one in the true tracking error).
#   z      pressure depth: a 0.01 %-of-full-scale sensor rated 1000 m has a 0.1 m error band;
#          zeroed at the surface, about half remains as an offset -> 50 mm bias; 5 mm noise once
#          blended with the INS vertical velocity, 1 mm output resolution, 50 ms latency (the
#          sensor is sampled at 20 Hz and held).
#   theta  INS pitch: 0.01 deg noise (1.7e-4 rad) and 0.01 deg bias (FOG INS attitude class).
#   psi    INS heading: 0.01 deg noise, 0.1 deg bias (1.75e-3 rad; FOG gyrocompassing, mid latitude).
#   u v w  DVL velocity through the INS filter: 2 mm/s noise, 1 mm/s bias (the DVL's +-0.1 cm/s
#          long-term term; its 0.2 % scale error would be 4 mm/s at 2 m/s, so 1 mm/s is for a
#          calibrated unit), one tick of latency.
#   q r    gyro rates: 2e-4 rad/s noise (0.01 deg/s: a FOG's angle random walk is far below that
#          at 100 Hz; this is the hull's vibration), 5e-6 rad/s bias (1 deg/h), one tick latency.
#
# Keys per signal (all optional, default 0, SI units of the signal):
#   noise          standard deviation of white Gaussian noise, drawn every tick
#   bias           constant offset
#   markov_std     standard deviation of a first-order Gauss-Markov (correlated) error ...
#   markov_time_s  ... and its correlation time [s] (needed when markov_std > 0)
#   quantum        output resolution (the value is rounded to a multiple of it; 0: none)
#   delay_s        latency: the value is this old (rounded to whole control ticks)
# The errors are drawn from one seeded generator (--nav-seed), in tick order, so a rerun, and a
# software-in-the-loop run with the same seed, see the same errors.
signals:
  x: {noise: 0.002, markov_std: 0.03, markov_time_s: 60.0, delay_s: 0.01}
  y: {noise: 0.002, markov_std: 0.03, markov_time_s: 60.0, delay_s: 0.01}
  z: {noise: 0.005, bias: 0.05, quantum: 0.001, delay_s: 0.05}
  theta: {noise: 1.7e-4, bias: 1.7e-4, delay_s: 0.01}
  psi: {noise: 1.7e-4, bias: 1.75e-3, delay_s: 0.01}
  u: {noise: 0.002, bias: 0.001, delay_s: 0.01}
  v: {noise: 0.002, bias: 0.001, delay_s: 0.01}
  w: {noise: 0.002, bias: 0.001, delay_s: 0.01}
  q: {noise: 2.0e-4, bias: 5.0e-6, delay_s: 0.01}
  r: {noise: 2.0e-4, bias: 5.0e-6, delay_s: 0.01}
