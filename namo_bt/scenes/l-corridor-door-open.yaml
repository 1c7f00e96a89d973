name: l-corridor-door-open
description: "L-shaped corridor like the paper's real-world scene, door open: the box 'door' stands in the dead-end niche, out of the way; navigation only"
bounds: [0.0, 0.0, 12.0, 10.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.2, 1.8, 0]
  goal: [8.7, 8.8, 90]
fixed:
  - {id: wall_below, center: [6.0, 0.5], size: [12.0, 1.0], yaw: 0}
  - {id: block_left, center: [3.95, 6.3], size: [7.9, 7.4], yaw: 0}
  - {id: block_right, center: [10.75, 6.3], size: [2.5, 7.4], yaw: 0}
  - {id: niche_end, center: [11.75, 1.8], size: [0.5, 1.6], yaw: 0}
movable:
  - {id: door, center: [10.6, 1.8], size: [0.6, 0.8, 0.5], yaw: 0}
