name: forest_hard
description: 'Hard forest after the paper''s Fig. 7 (gcm_env.forest_hard, seed 1):
  a sparse start plateau (3 parts), a dry river at x 8.5..11.5 m under a canopy from
  2 m to the ceiling on 5 trunks, and a dense goal plateau (32 parts); plateaus 0.6
  m high; 4 robots.'
bounds:
  min: [0.0, 0.0, 0.0]
  max: [20.0, 20.0, 5.0]
obstacles:
- type: box
  center: [4.25, 10.0, 0.3]
  size: [8.5, 20.0, 0.6]
- type: box
  center: [15.75, 10.0, 0.3]
  size: [8.5, 20.0, 0.6]
- type: box
  center: [10.0, 2.5, 3.5]
  size: [4.2, 5.0, 3.0]
- type: box
  center: [10.0, 7.5, 3.5]
  size: [4.2, 5.0, 3.0]
- type: box
  center: [10.0, 12.5, 3.5]
  size: [4.2, 5.0, 3.0]
- type: box
  center: [10.0, 17.5, 3.5]
  size: [4.2, 5.0, 3.0]
- type: cylinder
  center: [10.021, 18.559, 1.0]
  radius: 0.222
  height: 2.0
- type: cylinder
  center: [10.808, 6.425, 1.0]
  radius: 0.263
  height: 2.0
- type: cylinder
  center: [9.15, 14.817, 1.0]
  radius: 0.281
  height: 2.0
- type: cylinder
  center: [9.916, 3.047, 1.0]
  radius: 0.26
  height: 2.0
- type: cylinder
  center: [9.605, 9.719, 1.0]
  radius: 0.347
  height: 2.0
- type: sphere
  center: [7.897, 14.361, 0.712]
  radius: 0.396
- type: box
  center: [4.377, 2.548, 0.764]
  size: [1.174, 1.509, 0.328]
  yaw: 95.1
- type: cylinder
  center: [4.336, 14.909, 2.261]
  radius: 0.314
  height: 3.322
- type: cylinder
  center: [13.314, 15.866, 2.374]
  radius: 0.166
  height: 3.549
- type: cylinder
  center: [18.725, 9.455, 2.236]
  radius: 0.151
  height: 3.272
- type: cylinder
  center: [18.401, 5.768, 2.341]
  radius: 0.278
  height: 3.483
- type: sphere
  center: [12.989, 9.655, 0.413]
  radius: 0.654
- type: sphere
  center: [18.367, 1.517, 0.542]
  radius: 0.525
- type: cylinder
  center: [17.262, 3.764, 1.983]
  radius: 0.151
  height: 2.766
- type: sphere
  center: [17.262, 3.764, 3.366]
  radius: 0.664
- type: box
  center: [16.802, 7.68, 0.971]
  size: [0.974, 1.454, 0.742]
  yaw: 145.8
- type: cylinder
  center: [14.5, 10.847, 1.97]
  radius: 0.349
  height: 2.741
- type: sphere
  center: [14.5, 10.847, 3.341]
  radius: 0.644
- type: cylinder
  center: [14.705, 2.429, 2.018]
  radius: 0.207
  height: 2.835
- type: sphere
  center: [14.705, 2.429, 3.435]
  radius: 0.946
- type: box
  center: [19.476, 15.328, 0.991]
  size: [1.157, 1.509, 0.783]
  yaw: 90.1
- type: cylinder
  center: [14.131, 15.214, 2.447]
  radius: 0.18
  height: 3.694
- type: sphere
  center: [14.131, 15.214, 4.294]
  radius: 0.777
- type: box
  center: [19.233, 4.203, 0.883]
  size: [0.896, 1.206, 0.567]
  yaw: 68.7
- type: cylinder
  center: [15.78, 0.624, 1.998]
  radius: 0.344
  height: 2.797
- type: sphere
  center: [15.298, 4.36, 0.744]
  radius: 0.482
- type: cylinder
  center: [13.871, 16.771, 2.226]
  radius: 0.311
  height: 3.252
- type: sphere
  center: [13.871, 16.771, 3.852]
  radius: 1.056
- type: cylinder
  center: [15.981, 12.165, 2.256]
  radius: 0.187
  height: 3.311
- type: sphere
  center: [15.981, 12.165, 3.911]
  radius: 0.695
- type: cylinder
  center: [12.163, 3.692, 2.107]
  radius: 0.257
  height: 3.015
- type: cylinder
  center: [12.539, 11.931, 2.001]
  radius: 0.203
  height: 2.801
- type: sphere
  center: [12.539, 11.931, 3.401]
  radius: 1.045
- type: cylinder
  center: [16.94, 12.066, 2.262]
  radius: 0.236
  height: 3.324
- type: sphere
  center: [16.94, 12.066, 3.924]
  radius: 0.831
- type: cylinder
  center: [11.957, 1.888, 2.115]
  radius: 0.233
  height: 3.031
- type: sphere
  center: [14.302, 0.716, 0.699]
  radius: 0.356
- type: cylinder
  center: [17.095, 13.742, 1.853]
  radius: 0.155
  height: 2.507
- type: cylinder
  center: [16.148, 11.114, 2.19]
  radius: 0.235
  height: 3.18
- type: cylinder
  center: [15.419, 16.547, 2.18]
  radius: 0.227
  height: 3.16
fleet:
  start:
  - [1.0, 1.0, 2.1, 45.0]
  - [2.65, 1.0, 2.1, 45.0]
  - [1.0, 2.65, 2.1, 45.0]
  - [2.65, 2.65, 2.1, 45.0]
  goal:
  - [17.35, 17.35, 2.1, 45.0]
  - [19.0, 17.35, 2.1, 45.0]
  - [17.35, 19.0, 2.1, 45.0]
  - [19.0, 19.0, 2.1, 45.0]
