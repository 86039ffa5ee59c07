name: planar_academic
description: >-
  The academic scenario flattened for ground robots (pymunk dynamics): the same 12 x 5 m hall,
  1 m high, crossed by 4 robots at a fixed height of 0.5 m. Wall A (x = 4) has a narrow slot
  (y 1.0-1.9) and a wide gap (y 2.5-5.0); wall B (x = 8) a wide gap (y 0-2.5) and a narrow slot
  (y 3.0-4.1). In the middle chamber a pillar splits the way and the low block, which a
  quadrotor flies over, is an obstacle on the ground. The goal formation surrounds a thin pole.
bounds: {min: [0, 0, 0], max: [12, 5, 1]}
planar: {height: 0.5}
obstacles:
  # wall A at x = 4: solid y 0-1.0, narrow slot y 1.0-1.9, solid y 1.9-2.5, wide gap y 2.5-5.0
  - {type: box, center: [4.0, 0.5, 0.5], size: [0.3, 1.0, 1.0]}
  - {type: box, center: [4.0, 2.2, 0.5], size: [0.3, 0.6, 1.0]}
  # wall B at x = 8: wide gap y 0-2.5, solid y 2.5-3.0, narrow slot y 3.0-4.1, solid y 4.1-5.0
  - {type: box, center: [8.0, 2.75, 0.5], size: [0.3, 0.5, 1.0]}
  - {type: box, center: [8.0, 4.55, 0.5], size: [0.3, 0.9, 1.0]}
  # middle chamber: pillar and the low block (an obstacle at the robots' height)
  - {type: cylinder, center: [6.0, 2.5, 0.5], radius: 0.35, height: 1.0}
  - {type: box, center: [6.0, 4.3, 0.4], size: [1.2, 1.4, 0.8]}
  # a thin pole in the middle of the goal formation
  - {type: cylinder, center: [10.4, 2.5, 0.5], radius: 0.3, height: 1.0}
fleet:
  # squares of side 2 at 0.5 m height (diagonals 2.83 m > D: a 4-cycle, lambda2 = 2)
  start: [[0.6, 1.5, 0.5, 0], [0.6, 3.5, 0.5, 0], [2.6, 1.5, 0.5, 0], [2.6, 3.5, 0.5, 0]]
  goal: [[9.4, 1.5, 0.5, 0], [9.4, 3.5, 0.5, 0], [11.4, 1.5, 0.5, 0], [11.4, 3.5, 0.5, 0]]
