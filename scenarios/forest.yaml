name: forest
description: >-
  The paper's demonstrator (Solana et al. 2017, Sec. VII-C, Fig. 7): a 20 x 20 x 5 m forest
  crossed by 4 quadrotors from the bottom-left corner to the top-right corner. The start is over
  a low, nearly empty plateau (x 0-8, y 0-12, top at 1 m, two rocks); between it and the east
  plateau (x 12-20, y 4-20, top at 1.2 m) a dry river bed (x 8-12, at ground level, two rocks)
  runs under a canopy of three large leaves at about 3 m, lined with trees on both banks; the
  east plateau is cluttered with trees and rocks that leave narrow passages before the goal.
  Trees are vertical cylinder trunks with sphere crowns.
bounds: {min: [0, 0, 0], max: [20, 20, 5]}
obstacles:
  # ground: the two plateaus (the river bed and the north-west lowland stay at z = 0)
  - {type: box, center: [4.0, 6.0, 0.5], size: [8.0, 12.0, 1.0]}
  - {type: box, center: [16.0, 12.0, 0.6], size: [8.0, 16.0, 1.2]}
  # canopy over the dry river: three thin leaves
  - {type: box, center: [10.0, 6.0, 3.1], size: [6.0, 4.5, 0.2], yaw: 10}
  - {type: box, center: [10.2, 11.5, 3.25], size: [5.5, 4.5, 0.2], yaw: -15}
  - {type: box, center: [9.8, 16.8, 3.0], size: [6.0, 4.0, 0.2], yaw: 5}
  # rocks on the west plateau and in the river bed
  - {type: sphere, center: [5.5, 7.5, 1.0], radius: 0.8}
  - {type: box, center: [2.0, 10.0, 1.4], size: [1.2, 1.0, 0.8], yaw: 30}
  - {type: sphere, center: [9.5, 4.0, 0.3], radius: 0.6}
  - {type: sphere, center: [10.6, 14.5, 0.4], radius: 0.7}
  # trees on the river banks (trunk + crown)
  - {type: cylinder, center: [7.4, 3.0, 2.0], radius: 0.25, height: 4.0}
  - {type: sphere, center: [7.4, 3.0, 4.0], radius: 0.9}
  - {type: cylinder, center: [7.2, 9.5, 2.0], radius: 0.3, height: 4.0}
  - {type: sphere, center: [7.2, 9.5, 4.0], radius: 1.0}
  - {type: cylinder, center: [12.7, 7.5, 2.0], radius: 0.25, height: 4.0}
  - {type: sphere, center: [12.7, 7.5, 4.0], radius: 0.9}
  - {type: cylinder, center: [12.8, 14.5, 2.0], radius: 0.3, height: 4.0}
  - {type: sphere, center: [12.8, 14.5, 4.0], radius: 1.0}
  # trees in the north-west lowland
  - {type: cylinder, center: [2.5, 15.0, 1.75], radius: 0.25, height: 3.5}
  - {type: cylinder, center: [5.0, 17.5, 1.75], radius: 0.25, height: 3.5}
  - {type: cylinder, center: [3.0, 18.8, 1.75], radius: 0.2, height: 3.5}
  # the cluttered east plateau: trees and rocks with narrow passages
  - {type: cylinder, center: [14.5, 6.0, 2.1], radius: 0.25, height: 4.2}
  - {type: cylinder, center: [17.0, 7.0, 2.1], radius: 0.3, height: 4.2}
  - {type: sphere, center: [17.0, 7.0, 4.2], radius: 0.8}
  - {type: cylinder, center: [19.0, 9.5, 2.1], radius: 0.25, height: 4.2}
  - {type: cylinder, center: [14.2, 10.5, 2.1], radius: 0.3, height: 4.2}
  - {type: sphere, center: [14.2, 10.5, 4.2], radius: 0.9}
  - {type: cylinder, center: [16.6, 11.8, 2.1], radius: 0.25, height: 4.2}
  - {type: cylinder, center: [15.0, 14.8, 2.1], radius: 0.3, height: 4.2}
  - {type: sphere, center: [15.0, 14.8, 4.2], radius: 0.9}
  - {type: cylinder, center: [18.2, 14.0, 2.1], radius: 0.25, height: 4.2}
  - {type: cylinder, center: [13.8, 18.2, 2.1], radius: 0.25, height: 4.2}
  - {type: sphere, center: [16.0, 9.2, 1.5], radius: 0.7}
  - {type: box, center: [18.5, 11.8, 1.6], size: [1.4, 1.0, 0.8], yaw: 20}
  - {type: sphere, center: [13.5, 12.6, 1.4], radius: 0.6}
  - {type: box, center: [19.0, 15.3, 1.45], size: [1.0, 0.8, 0.5], yaw: -25}
fleet:
  # regular tetrahedra of side 2 (every pair at the preferred distance: lambda2 = 4)
  start: [[3.655, 2.5, 1.8, 45], [1.923, 3.5, 1.8, 45], [1.923, 1.5, 1.8, 45], [2.5, 2.5, 3.433, 45]]
  goal: [[18.655, 17.5, 2.0, 45], [16.923, 18.5, 2.0, 45], [16.923, 16.5, 2.0, 45], [17.5, 17.5, 3.633, 45]]
