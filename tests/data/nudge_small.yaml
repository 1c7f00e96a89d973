name: nudge-small
bounds: [0.0, 0.0, 4.0, 4.0]
robot:
  footprint: [0.21, 0.21]
  start: [0.6, 3.3, 0.0]
  goal: [2.6, 0.9, 0.0]
fixed:
- {id: wall_left, center: [0.75, 2.0], size: [1.5, 0.1], yaw: 0.0}
- {id: wall_right, center: [3.225, 2.0], size: [1.55, 0.1], yaw: 0.0}
- {id: jamb, center: [2.5, 2.5], size: [0.1, 0.9], yaw: 0.0}
- {id: shelf, center: [2.0, 3.0], size: [0.6, 0.3], yaw: 0.0}
movable:
- {id: gap_box, center: [2.02, 2.315], size: [0.5, 0.43, 0.5], yaw: 0.0, mass: 20.0}
planner:
  safety_margin: 0.05
