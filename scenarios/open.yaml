name: open
description: >-
  Free space, no obstacles: a 20 x 10 x 4 m volume that 4 robots cross from the left end (a
  flat square of side 2 at 2 m height, lambda2 = 2) to the right end (a regular tetrahedron of
  side 2, lambda2 = 4). Only the inter-robot requirements (range, preferred distance, downwash
  keep-out) act; a baseline for planners and a sanity check for learning.
bounds: {min: [0, 0, 0], max: [20, 10, 4]}
obstacles: []
fleet:
  start: [[1.5, 4.0, 2.0, 0], [1.5, 6.0, 2.0, 0], [3.5, 4.0, 2.0, 0], [3.5, 6.0, 2.0, 0]]
  goal: [[18.155, 5.0, 1.2, 0], [16.423, 6.0, 1.2, 0], [16.423, 4.0, 1.2, 0], [17.0, 5.0, 2.833, 0]]
