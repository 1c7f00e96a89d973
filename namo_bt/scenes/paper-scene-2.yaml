name: paper-scene-2
description: "Paper Table I scene 2: no navigation-only path; NAMO-A takes the short corridor and needs a compound relocation (push out, switch, push aside) of o2 at its exit, NAMO-B takes the long upper passage through a doorway blocked by o1; the cheaper NAMO-A is chosen"
bounds: [0.0, 0.0, 14.0, 11.0]
robot:
  footprint: [0.9, 0.6]
  start: [1.5, 2.0, 0]
  goal: [12.5, 2.0, 0]
fixed:
  - {id: block_low, center: [7.0, 0.7], size: [4.0, 1.4], yaw: 0}
  - {id: block_high, center: [7.0, 5.2], size: [4.0, 5.2], yaw: 0}
  - {id: door_wall_low, center: [7.0, 8.25], size: [0.2, 0.9], yaw: 0}
  - {id: door_wall_high, center: [7.0, 10.55], size: [0.2, 0.9], yaw: 0}
movable:
  - {id: o1, center: [7.0, 9.4], size: [0.8, 0.6, 0.5], yaw: 0}
  - {id: o2, center: [8.9, 2.0], size: [0.8, 0.6, 0.5], yaw: 0}
