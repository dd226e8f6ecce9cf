# Scripted drive for the placeholder main job: launch, speed steps, a steady corner, a slalom, stop.
# points: [t (s), road-wheel steering angle (rad, + = left), desired speed v_des (m/s)]
name: demo
points:
  - [0.0, 0.0, 0.0]
  - [1.0, 0.0, 6.0]
  - [10.0, 0.0, 6.0]
  - [10.1, 0.0, 10.0]
  - [20.0, 0.0, 10.0]
  - [22.0, 0.08, 10.0]
  - [32.0, 0.08, 10.0]
  - [34.0, 0.0, 8.0]
  - [36.0, 0.06, 8.0]
  - [38.0, -0.06, 8.0]
  - [40.0, 0.06, 8.0]
  - [42.0, -0.06, 8.0]
  - [44.0, 0.0, 8.0]
  - [46.0, 0.0, 0.0]
  - [55.0, 0.0, 0.0]
