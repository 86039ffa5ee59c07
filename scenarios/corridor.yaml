name: corridor
description: >-
  A ladder rung between open and academic: a 16 x 6 x 3 m hall whose middle third (x = 5 to 11)
  is a straight, full-height corridor 3.6 m wide (y = 1.2 to 4.8). The 4 quadrotors fly a flat
  square of side 2 at 1.5 m height (lambda2 = 2) from the left end to the right end; the walls
  are 0.8 m from the square's sides, inside the obstacle ramp (d_M = 0.5 m) only if the fleet
  drifts sideways, and the straight line through the corridor is a solution.
bounds: {min: [0, 0, 0], max: [16, 6, 3]}
obstacles:
  - {type: box, center: [8.0, 0.6, 1.5], size: [6.0, 1.2, 3.0]}
  - {type: box, center: [8.0, 5.4, 1.5], size: [6.0, 1.2, 3.0]}
fleet:
  start: [[1.0, 2.0, 1.5, 0], [1.0, 4.0, 1.5, 0], [3.0, 2.0, 1.5, 0], [3.0, 4.0, 1.5, 0]]
  goal: [[13.0, 2.0, 1.5, 0], [13.0, 4.0, 1.5, 0], [15.0, 2.0, 1.5, 0], [15.0, 4.0, 1.5, 0]]
