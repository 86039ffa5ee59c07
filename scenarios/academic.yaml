name: academic
description: >-
  The paper's small test scenario (Solana et al. 2017, Sec. VII-A): a 12 x 5 x 2 m hall that a
  fleet of 4 quadrotors crosses from the left end to the right end. Two full-height walls
  (x = 4 and x = 8) each have a wide (2.5 m) and a narrow (0.9 m / 1.1 m) opening on opposite
  sides, so the fleet either squeezes in single file through a slot or takes a wide gap and
  crosses the middle chamber diagonally. In the chamber a pillar splits the way, a low block
  (0.8 m high) must be flown over and a beam hanging from the ceiling (down to 1.3 m) must be
  flown under. The goal formation surrounds a thin pole.
bounds: {min: [0, 0, 0], max: [12, 5, 2]}
obstacles:
  # wall A at x = 4: solid y 0-1.0, narrow slot y 1.0-1.9, solid y 1.9-2.5, wide gap y 2.5-5.0
  - {type: box, center: [4.0, 0.5, 1.0], size: [0.3, 1.0, 2.0]}
  - {type: box, center: [4.0, 2.2, 1.0], size: [0.3, 0.6, 2.0]}
  # wall B at x = 8: wide gap y 0-2.5, solid y 2.5-3.0, narrow slot y 3.0-4.1, solid y 4.1-5.0
  - {type: box, center: [8.0, 2.75, 1.0], size: [0.3, 0.5, 2.0]}
  - {type: box, center: [8.0, 4.55, 1.0], size: [0.3, 0.9, 2.0]}
  # middle chamber: pillar, low block (fly over), hanging beam (fly under)
  - {type: cylinder, center: [6.0, 2.5, 1.0], radius: 0.35, height: 2.0}
  - {type: box, center: [6.0, 4.3, 0.4], size: [1.2, 1.4, 0.8]}
  - {type: box, center: [6.5, 0.9, 1.65], size: [0.6, 1.8, 0.7]}
  # a thin pole in the middle of the goal formation
  - {type: cylinder, center: [10.4, 2.5, 1.0], radius: 0.3, height: 2.0}
fleet:
  # squares of side 2 at 1 m height (diagonals 2.83 m > D: a 4-cycle, lambda2 = 2)
  start: [[0.6, 1.5, 1.0, 0], [0.6, 3.5, 1.0, 0], [2.6, 1.5, 1.0, 0], [2.6, 3.5, 1.0, 0]]
  goal: [[9.4, 1.5, 1.0, 0], [9.4, 3.5, 1.0, 0], [11.4, 1.5, 1.0, 0], [11.4, 3.5, 1.0, 0]]
