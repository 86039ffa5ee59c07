name: wall_gap
description: >-
  A ladder rung just below academic: a 14 x 7 x 3 m hall cut at x = 7 by one full-height wall
  (0.3 m thick) with a single gap 3.2 m wide (y = 3.0 to 6.2). Start and goal are flat squares
  of side 2 at 1.5 m height centred on y = 2.5, so the straight line runs into the wall: the
  fleet must move sideways by about 2 m, pass the gap (0.6 m to spare on each side) and come
  back.
bounds: {min: [0, 0, 0], max: [14, 7, 3]}
obstacles:
  - {type: box, center: [7.0, 1.5, 1.5], size: [0.3, 3.0, 3.0]}
  - {type: box, center: [7.0, 6.6, 1.5], size: [0.3, 0.8, 3.0]}
fleet:
  start: [[1.0, 1.5, 1.5, 0], [1.0, 3.5, 1.5, 0], [3.0, 1.5, 1.5, 0], [3.0, 3.5, 1.5, 0]]
  goal: [[11.0, 1.5, 1.5, 0], [11.0, 3.5, 1.5, 0], [13.0, 1.5, 1.5, 0], [13.0, 3.5, 1.5, 0]]
