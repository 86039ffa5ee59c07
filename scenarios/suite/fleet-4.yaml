name: fleet-4
description: 'Procedural forest (gcm_env.generate.generate_forest, seed 2): 20 x 20
  x 5 m, density 0.03/m^2, 9 trees and 3 rocks; 4 robots cross from the (min x, min
  y) corner to the opposite one.'
bounds:
  min: [0.0, 0.0, 0.0]
  max: [20.0, 20.0, 5.0]
obstacles:
- type: sphere
  center: [5.375, 6.091, 0.091]
  radius: 0.66
- type: cylinder
  center: [3.945, 1.37, 1.796]
  radius: 0.281
  height: 3.593
- type: sphere
  center: [3.945, 1.37, 3.593]
  radius: 0.86
- type: cylinder
  center: [13.284, 8.502, 1.887]
  radius: 0.343
  height: 3.775
- type: sphere
  center: [13.284, 8.502, 3.775]
  radius: 0.712
- type: box
  center: [7.012, 10.215, 0.315]
  size: [0.85, 1.517, 0.63]
  yaw: 124.90000000000002
- type: cylinder
  center: [12.206, 16.39, 1.629]
  radius: 0.289
  height: 3.259
- type: sphere
  center: [12.206, 16.39, 3.259]
  radius: 0.73
- type: cylinder
  center: [7.771, 19.189, 1.681]
  radius: 0.303
  height: 3.361
- type: sphere
  center: [7.771, 19.189, 3.361]
  radius: 0.703
- type: cylinder
  center: [3.815, 12.014, 2.0]
  radius: 0.154
  height: 3.999
- type: sphere
  center: [3.815, 12.014, 3.999]
  radius: 0.87
- type: cylinder
  center: [9.777, 12.333, 1.938]
  radius: 0.337
  height: 3.876
- type: sphere
  center: [9.777, 12.333, 3.876]
  radius: 0.97
- type: cylinder
  center: [10.127, 19.016, 1.792]
  radius: 0.288
  height: 3.583
- type: sphere
  center: [10.127, 19.016, 3.583]
  radius: 0.778
- type: cylinder
  center: [18.287, 15.521, 1.383]
  radius: 0.209
  height: 2.765
- type: sphere
  center: [2.441, 1.415, -0.133]
  radius: 0.491
- type: cylinder
  center: [7.858, 7.401, 1.486]
  radius: 0.151
  height: 2.972
- type: sphere
  center: [7.858, 7.401, 2.972]
  radius: 0.864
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
