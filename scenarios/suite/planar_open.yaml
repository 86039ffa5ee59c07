name: planar_open
description: >-
  Ground robots (a fixed height of 0.5 m) crossing a 14 x 6 m yard past three pillars and a
  crate: a planar scenario of the bench suite, easier than planar_academic.
bounds: {min: [0, 0, 0], max: [14, 6, 1]}
planar: {height: 0.5}
obstacles:
  - {type: cylinder, center: [5.0, 2.0, 0.5], radius: 0.4, height: 1.0}
  - {type: cylinder, center: [7.0, 4.2, 0.5], radius: 0.4, height: 1.0}
  - {type: cylinder, center: [9.0, 1.6, 0.5], radius: 0.4, height: 1.0}
  - {type: box, center: [7.0, 0.5, 0.5], size: [1.0, 1.0, 1.0], yaw: 20}
fleet:
  start: [[0.8, 2.0, 0.5, 0], [0.8, 4.0, 0.5, 0], [2.8, 2.0, 0.5, 0], [2.8, 4.0, 0.5, 0]]
  goal: [[11.2, 2.0, 0.5, 0], [11.2, 4.0, 0.5, 0], [13.2, 2.0, 0.5, 0], [13.2, 4.0, 0.5, 0]]
