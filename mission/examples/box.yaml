# A box-shaped 3-D survey: four waypoints on a 110 m x 60 m box, down to 15 m, then back to the
# origin at the surface. Local NED metres from the configured origin (north, east, depth), 4 m
# acceptance radius, 1.5 m/s. The legs are long next to the vehicle's 12.5 m turn radius
# (GUI_R_MAX 0.12 rad/s at 1.5 m/s), so the reference settles on each leg before its waypoint.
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
