# A box-shaped 3-D survey: four waypoints on a 110 m x 60 m box, down to 15 m, then back to the
# origin at the surface. Local NED metres from the configured origin (north, east, depth), 4 m
# acceptance radius, 1.5 m/s. Each corner is flown by: the turn starts 12.5 m before the waypoint
# (GUI_R_MAX 0.12 rad/s at 1.5 m/s) and cuts the corner by at most 5.2 m; in SIL the track stays
# within 3.1 m of the planned box (plan_deviation_max_m in summary.json), every waypoint reached.
# Fly it in simulation with the README's first command; check it with:
#   auv-mission validate mission/examples/box.yaml
format: auv-mission/1
items:
  - speed: 1.5
  - waypoint: {north: 50.0, east: 0.0, depth: 5.0, radius: 4.0}
  - waypoint: {north: 50.0, east: 60.0, depth: 10.0, radius: 4.0}
  - waypoint: {north: -60.0, east: 60.0, depth: 15.0, radius: 4.0}
  - waypoint: {north: -60.0, east: 0.0, depth: 10.0, radius: 4.0}
  - return: true
