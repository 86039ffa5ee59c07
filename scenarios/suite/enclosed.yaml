name: enclosed
description: >-
  No path exists: the goal formation is sealed inside a closed box (six walls 0.1 m thick) at the
  right end of a 12 x 5 x 3 m hall. Start and goal are valid configurations, so a planner must
  search and then report "no path" at its budget.
bounds: {min: [0, 0, 0], max: [12, 5, 3]}
obstacles:
  - {type: box, center: [7.95, 2.5, 1.5], size: [0.1, 3.2, 1.2]}
  - {type: box, center: [11.05, 2.5, 1.5], size: [0.1, 3.2, 1.2]}
  - {type: box, center: [9.5, 0.95, 1.5], size: [3.2, 0.1, 1.2]}
  - {type: box, center: [9.5, 4.05, 1.5], size: [3.2, 0.1, 1.2]}
  - {type: box, center: [9.5, 2.5, 0.95], size: [3.2, 3.2, 0.1]}
  - {type: box, center: [9.5, 2.5, 2.05], size: [3.2, 3.2, 0.1]}
fleet:
  start: [[1, 1.5, 1.5, 0], [1, 3.5, 1.5, 0], [3, 1.5, 1.5, 0], [3, 3.5, 1.5, 0]]
  goal: [[8.5, 1.5, 1.5, 0], [8.5, 3.5, 1.5, 0], [10.5, 1.5, 1.5, 0], [10.5, 3.5, 1.5, 0]]
