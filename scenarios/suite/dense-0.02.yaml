name: dense-0.02
description: 'Procedural forest (gcm_env.generate.generate_forest, seed 1): 20 x 20
  x 5 m, density 0.02/m^2, 6 trees and 2 rocks; 4 robots cross from the (min x, min
  y) corner to the opposite one.'
bounds:
  min: [0.0, 0.0, 0.0]
  max: [20.0, 20.0, 5.0]
obstacles:
- type: cylinder
  center: [10.229, 18.739, 1.609]
  radius: 0.34
  height: 3.218
- type: sphere
  center: [10.229, 18.739, 3.218]
  radius: 1.097
- type: cylinder
  center: [8.238, 10.962, 1.778]
  radius: 0.301
  height: 3.557
- type: sphere
  center: [8.238, 10.962, 3.557]
  radius: 1.073
- type: cylinder
  center: [6.182, 9.098, 1.528]
  radius: 0.231
  height: 3.055
- type: sphere
  center: [6.182, 9.098, 3.055]
  radius: 1.05
- type: cylinder
  center: [19.117, 10.312, 1.958]
  radius: 0.275
  height: 3.915
- type: cylinder
  center: [18.096, 1.068, 1.422]
  radius: 0.242
  height: 2.844
- type: cylinder
  center: [16.841, 11.803, 1.757]
  radius: 0.318
  height: 3.514
- type: sphere
  center: [16.841, 11.803, 3.514]
  radius: 1.052
- type: box
  center: [3.17, 16.201, 0.217]
  size: [0.711, 1.383, 0.434]
  yaw: 14.7
- type: sphere
  center: [16.891, 17.009, -0.137]
  radius: 0.464
fleet:
  start:
  - [1.0, 1.0, 1.5, 45.0]
  - [2.65, 1.0, 1.5, 45.0]
  - [1.0, 2.65, 1.5, 45.0]
  - [2.65, 2.65, 1.5, 45.0]
  goal:
  - [17.35, 17.35, 1.5, 45.0]
  - [19.0, 17.35, 1.5, 45.0]
  - [17.35, 19.0, 1.5, 45.0]
  - [19.0, 19.0, 1.5, 45.0]
