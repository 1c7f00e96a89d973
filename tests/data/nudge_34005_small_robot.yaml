name: nudge-34005-robot0.75x0.5
description: 'nudge seed 34005. Two rooms; the wall between them has a 0.98 m doorway; box nudge_box (1.31 x 1.26
  m) stands pressed against the wall and leaves 0.53 m of it open; a wall stub lets it slide only 0.34 m along the
  wall, and 0.31 m opens the way. Witness: push nudge_box toward 0 deg by 0.31 m (robot line 0.04 m off the box
  centre); then drive to the goal. witness-data: push(nudge_box,0,0.3065,-0.0408);lane(5.0055,5.0722,5.0055,6.7458);lane(4.9358,3.7277,4.9358,6.7458)'
bounds: [0.0, 0.0, 8.092, 10.7262]
robot:
  footprint: [0.75, 0.5]
  start: [1.3348, 1.8189, 174.4726]
  goal: [6.5672, 9.7663, 37.5971]
fixed:
- id: wall_0
  center: [6.7936, 5.909]
  size: [2.5967, 0.2735]
  yaw: 0.0
- id: wall_1
  center: [2.2578, 5.909]
  size: [4.5157, 0.2735]
  yaw: 0.0
- id: stub
  center: [6.7278, 5.0494]
  size: [0.1601, 1.4457]
  yaw: 0.0
movable:
- id: nudge_box
  center: [5.6798, 5.113]
  size: [1.2606, 1.3145, 0.4185]
  yaw: 0.0
  mass: 24.1607
  friction: 0.6819
