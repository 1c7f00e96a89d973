name: paper-scene-6
description: "Dependency scene (paper Fig. 5 in spirit): key blocker o2 in a hallway can only be pushed up into the store room, whose entrance is occupied by o1 (o1 < o2); o3 is a bystander"
bounds: [0.0, 0.0, 12.0, 9.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 5.0, 0]
  goal: [10.5, 5.0, 0]
fixed:
  - {id: wall1, center: [6.0, 0.6], size: [6, 1.2], yaw: 0}
  - {id: wall2, center: [8.25, 2.65], size: [1.5, 2.9], yaw: 0}
  - {id: wall3, center: [7.4, 4.225], size: [3.2, 0.25], yaw: 0}
  - {id: wall4, center: [3.65, 5.7], size: [1.3, 0.1], yaw: 0}
  - {id: wall5, center: [7.35, 5.7], size: [3.3, 0.1], yaw: 0}
  - {id: wall6, center: [8.7, 7.275], size: [0.6, 3.05], yaw: 0}
  - {id: wall7, center: [6.0, 8.9], size: [6, 0.2], yaw: 0}
movable:
  - {id: o1, center: [5.0, 6.3], size: [0.7, 0.7, 0.5], yaw: 0}
  - {id: o2, center: [5.0, 5.0], size: [0.7, 0.7, 0.5], yaw: 0}
  - {id: o3, center: [1.5, 7.8], size: [0.8, 0.6, 0.5], yaw: 0}
