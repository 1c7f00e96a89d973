name: paper-scene-4
description: "Paper Table I scene 4: a slightly wider (1.3 m) corridor whose mouth o2 blocks from outside; a short sideways push clears it, cheaper than the detour"
bounds: [0.0, 0.0, 14.0, 10.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 2.0, 0]
  goal: [12.5, 2.0, 0]
fixed:
  - {id: block_low, center: [7.0, 0.675], size: [4.0, 1.35], yaw: 0}
  - {id: block_high, center: [7.0, 5.225], size: [4.0, 5.15], yaw: 0}
movable:
  - {id: o1, center: [2.5, 8.6], size: [0.8, 0.6, 0.5], yaw: 0}
  - {id: o2, center: [4.1, 2.0], size: [0.6, 0.8, 0.5], yaw: 0}
