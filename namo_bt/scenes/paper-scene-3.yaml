name: paper-scene-3
description: "Paper Table I scene 3: o2 sits deep in a narrow (1.2 m) corridor; relocating it costs more than the detour saves, so navigation-only is chosen"
bounds: [0.0, 0.0, 14.0, 10.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 2.0, 0]
  goal: [12.5, 2.0, 0]
fixed:
  - {id: block_low, center: [7.0, 0.7], size: [4.0, 1.4], yaw: 0}
  - {id: block_high, center: [7.0, 5.2], size: [4.0, 5.2], yaw: 0}
movable:
  - {id: o1, center: [2.5, 8.6], size: [0.8, 0.6, 0.5], yaw: 0}
  - {id: o2, center: [7.8, 2.0], size: [0.8, 0.6, 0.5], yaw: 0}
