name: warehouse
description: >-
  A planar scenario for ground robots (pymunk dynamics): a 14 x 8 m warehouse floor that a fleet
  of 4 robots crosses from the loading bay (left) to the dispatch area (right) at a fixed height
  of 0.5 m. Every obstacle spans the full height (0 to 1 m), so the world is 2D at any height.
  Shelf row A (x = 5) leaves a wide 2 m aisle (y 3.5-5.5) and a 0.5 m slit along the bottom
  wall, too narrow for the fleet's keep-out distances; shelf row B (x = 9) leaves only a 1.3 m
  aisle near the top (y 5.5-6.8), so the fleet must climb from the wide aisle past a crate turned
  by 30 degrees and file through. Pillars stand in the loading bay, the open floor and the
  dispatch area.
bounds: {min: [0, 0, 0], max: [14, 8, 1]}
planar: {height: 0.5}
obstacles:
  # shelf row A at x = 5: y 0.5-3.5 and y 5.5-7.5, wide aisle y 3.5-5.5 between them
  - {type: box, center: [5.0, 2.0, 0.5], size: [1.0, 3.0, 1.0]}
  - {type: box, center: [5.0, 6.5, 0.5], size: [1.0, 2.0, 1.0]}
  # shelf row B at x = 9: y 0-5.5 and y 6.8-8, narrow aisle y 5.5-6.8
  - {type: box, center: [9.0, 2.75, 0.5], size: [1.0, 5.5, 1.0]}
  - {type: box, center: [9.0, 7.4, 0.5], size: [1.0, 1.2, 1.0]}
  # building pillars
  - {type: cylinder, center: [2.5, 6.5, 0.5], radius: 0.3, height: 1.0}
  - {type: cylinder, center: [7.0, 1.5, 0.5], radius: 0.3, height: 1.0}
  - {type: cylinder, center: [11.5, 6.5, 0.5], radius: 0.3, height: 1.0}
  # a crate left on the floor, turned by 30 degrees
  - {type: box, center: [7.0, 6.0, 0.5], size: [0.8, 0.8, 1.0], yaw: 30}
fleet:
  # squares of side 1.5 m at 0.5 m height (every pair within range: lambda2 close to 4)
  start: [[1.0, 2.5, 0.5, 0], [1.0, 4.0, 0.5, 0], [2.5, 2.5, 0.5, 0], [2.5, 4.0, 0.5, 0]]
  goal: [[11.5, 2.5, 0.5, 0], [11.5, 4.0, 0.5, 0], [13.0, 2.5, 0.5, 0], [13.0, 4.0, 0.5, 0]]
