name: dense-0.08
description: 'Procedural forest (gcm_env.generate.generate_forest, seed 1): 20 x 20
  x 5 m, density 0.08/m^2, 19 trees and 13 rocks; 4 robots cross from the (min x,
  min y) corner to the opposite one.'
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
- type: sphere
  center: [12.827, 14.266, 0.036]
  radius: 0.429
- type: cylinder
  center: [15.918, 18.995, 2.046]
  radius: 0.246
  height: 4.092
- type: sphere
  center: [15.918, 18.995, 4.092]
  radius: 0.954
- type: box
  center: [0.775, 13.365, 0.236]
  size: [1.474, 1.226, 0.472]
  yaw: 138.3
- type: cylinder
  center: [13.712, 3.764, 1.572]
  radius: 0.151
  height: 3.144
- type: sphere
  center: [13.712, 3.764, 3.144]
  radius: 0.664
- type: box
  center: [12.583, 7.68, 0.371]
  size: [0.974, 1.454, 0.742]
  yaw: 145.8
- type: cylinder
  center: [6.931, 10.847, 1.558]
  radius: 0.349
  height: 3.115
- type: sphere
  center: [6.931, 10.847, 3.115]
  radius: 0.644
- type: sphere
  center: [5.301, 15.105, -0.025]
  radius: 0.526
- type: cylinder
  center: [7.433, 2.429, 1.611]
  radius: 0.207
  height: 3.221
- type: sphere
  center: [7.433, 2.429, 3.221]
  radius: 0.946
- type: box
  center: [19.151, 15.328, 0.391]
  size: [1.157, 1.509, 0.783]
  yaw: 90.1
- type: cylinder
  center: [1.795, 9.776, 1.754]
  radius: 0.177
  height: 3.509
- type: sphere
  center: [16.732, 2.715, -0.086]
  radius: 0.535
- type: box
  center: [16.62, 7.867, 0.258]
  size: [1.263, 1.074, 0.516]
  yaw: 71.2
- type: box
  center: [18.554, 4.203, 0.283]
  size: [0.896, 1.206, 0.567]
  yaw: 68.7
- type: cylinder
  center: [10.074, 0.624, 1.589]
  radius: 0.344
  height: 3.178
- type: sphere
  center: [8.89, 4.36, 0.144]
  radius: 0.482
- type: cylinder
  center: [5.386, 16.771, 1.847]
  radius: 0.311
  height: 3.695
- type: sphere
  center: [5.386, 16.771, 3.695]
  radius: 1.056
- type: cylinder
  center: [0.814, 8.968, 1.47]
  radius: 0.245
  height: 2.941
- type: sphere
  center: [0.814, 8.968, 2.941]
  radius: 0.937
- type: cylinder
  center: [7.823, 15.658, 1.925]
  radius: 0.322
  height: 3.849
- type: cylinder
  center: [10.567, 12.165, 1.881]
  radius: 0.187
  height: 3.762
- type: sphere
  center: [10.567, 12.165, 3.762]
  radius: 0.695
- type: cylinder
  center: [2.116, 11.931, 1.591]
  radius: 0.203
  height: 3.182
- type: sphere
  center: [2.116, 11.931, 3.182]
  radius: 1.045
- type: cylinder
  center: [12.923, 12.066, 1.889]
  radius: 0.236
  height: 3.778
- type: sphere
  center: [12.923, 12.066, 3.778]
  radius: 0.831
- type: sphere
  center: [6.443, 0.716, 0.099]
  radius: 0.356
- type: cylinder
  center: [14.915, 6.854, 1.629]
  radius: 0.227
  height: 3.259
- type: box
  center: [8.424, 1.892, 0.313]
  size: [0.628, 0.624, 0.626]
  yaw: 16.6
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
