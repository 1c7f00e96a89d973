name: mission-tiny
description: "Test scene for `namo-bt run`: a compact L-shaped corridor whose corner is blocked by the box 'door'; one short straight push into the dead-end niche opens the turn"
bounds: [0.0, 0.0, 6.5, 6.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.0, 1.8, 0]
  goal: [3.8, 5.0, 90]
fixed:
  - {id: wall_below, center: [3.25, 0.5], size: [6.5, 1.0], yaw: 0}
  - {id: block_left, center: [1.5, 4.3], size: [3.0, 3.4], yaw: 0}
  - {id: block_right, center: [5.55, 4.3], size: [1.9, 3.4], yaw: 0}
  - {id: niche_end, center: [6.25, 1.8], size: [0.5, 1.6], yaw: 0}
movable:
  - {id: door, center: [3.8, 1.8], size: [0.6, 0.8, 0.5], yaw: 0}
