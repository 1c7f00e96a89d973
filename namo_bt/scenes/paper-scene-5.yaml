name: paper-scene-5
description: "Dependency scene (paper Fig. 5 in spirit): key blockers o2, o3 in a hallway; the room the robot needs to push each sideways is occupied by o1 and o4 (o1 < o2, o4 < o3)"
bounds: [0.0, 0.0, 17.0, 9.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 5.0, 0]
  goal: [15.5, 5.0, 0]
fixed:
  - {id: wall1, center: [8.5, 0.2], size: [11, 0.4], yaw: 0}
  - {id: wall2, center: [7.75, 2.25], size: [0.5, 3.7], yaw: 0}
  - {id: wall3, center: [13.7, 2.25], size: [0.6, 3.7], yaw: 0}
  - {id: wall4, center: [6.9, 4.225], size: [2.2, 0.25], yaw: 0}
  - {id: wall5, center: [12.4, 4.225], size: [3.2, 0.25], yaw: 0}
  - {id: wall6, center: [3.65, 5.925], size: [1.3, 0.55], yaw: 0}
  - {id: wall7, center: [7.5, 5.925], size: [3.6, 0.55], yaw: 0}
  - {id: wall8, center: [12.35, 5.925], size: [3.3, 0.55], yaw: 0}
  - {id: wall9, center: [3.3, 7.2], size: [0.6, 2.0], yaw: 0}
  - {id: wall10, center: [7.5, 7.2], size: [2.2, 2.0], yaw: 0}
  - {id: wall11, center: [12.7, 7.2], size: [2.6, 2.0], yaw: 0}
  - {id: wall12, center: [8.5, 8.6], size: [11, 0.8], yaw: 0}
movable:
  - {id: o1, center: [5.0, 3.5], size: [0.7, 0.7, 0.5], yaw: 0}
  - {id: o2, center: [5.0, 5.0], size: [0.7, 0.7, 0.5], yaw: 0}
  - {id: o3, center: [10.0, 5.0], size: [0.7, 0.7, 0.5], yaw: 0}
  - {id: o4, center: [10.0, 3.5], size: [0.7, 0.7, 0.5], yaw: 0}
