name: against_wall-23001
description: 'against_wall seed 23001. Two rooms; the wall between them has a 0.86 m doorway; box wall_box (0.86
  x 1.12 m) stands pressed against the wall in front of it on the start side. Witness: push wall_box toward -90
  deg by 1.20 m (robot line 0.27 m off the box centre); then drive to the goal. witness-data: push(wall_box,-90,1.2,-0.2704);lane(3.2825,3.2801,4.9613,3.2801)'
bounds: [0.0, 0.0, 9.1449, 7.5318]
robot:
  footprint: [0.9, 0.6]
  start: [1.469, 1.9576, 167.1031]
  goal: [6.4039, 6.5169, -141.4996]
fixed:
- id: wall_0
  center: [4.1219, 1.4259]
  size: [0.2787, 2.8519]
  yaw: 0.0
- id: wall_1
  center: [4.1219, 5.6201]
  size: [0.2787, 3.8234]
  yaw: 0.0
movable:
- id: wall_box
  center: [3.5529, 3.2277]
  size: [0.8553, 1.121, 0.6989]
  yaw: 0.0
  mass: 15.1982
  friction: 0.5148
