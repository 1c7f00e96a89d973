name: paper-scene-1
description: "Paper Table I scene 1: no navigation-only path; the two doorways are blocked by o1 and o2 (both key blockers), which are pushed aside"
bounds: [0.0, 0.0, 14.0, 9.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 4.5, 0]
  goal: [12.5, 4.5, 0]
fixed:
  - {id: wall_a_south, center: [4.5, 1.9], size: [0.2, 3.8], yaw: 0}
  - {id: wall_a_north, center: [4.5, 7.1], size: [0.2, 3.8], yaw: 0}
  - {id: wall_b_south, center: [9.5, 1.9], size: [0.2, 3.8], yaw: 0}
  - {id: wall_b_north, center: [9.5, 7.1], size: [0.2, 3.8], yaw: 0}
movable:
  - {id: o1, center: [4.5, 4.5], size: [0.8, 0.6, 0.5], yaw: 0}
  - {id: o2, center: [9.5, 4.5], size: [0.8, 0.6, 0.5], yaw: 0}
