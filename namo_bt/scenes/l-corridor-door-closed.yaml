name: l-corridor-door-closed
description: "L-shaped corridor like the paper's real-world scene, door closed: the box 'door' blocks the corner; a short straight push into the dead-end niche opens the turn"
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
  - {id: door, center: [8.7, 1.8], size: [0.6, 0.8, 0.5], yaw: 0}
