# tools/gen_scenes.py against_wall seed 4201, drawn before its witnesses had to be held by a wall
# (an off-centre push slides a box only along a wall beside it); kept as drawn: the planner once
# failed on it (tests/test_planning_families.py)
name: against_wall-4201
description: 'against_wall seed 4201. Two rooms; the wall between them has a 1.10
  m doorway; box wall_box (0.92 x 1.03 m) stands pressed against the wall in front
  of it on the start side. Witness: push wall_box toward 180 deg by 1.20 m (robot
  line 0.24 m off the box centre); then drive to the goal. witness-data: push(wall_box,180,1.2,0.2366);lane(6.0041,3.2819,6.0041,4.8671)'
bounds:
- 0.0
- 0.0
- 9.733
- 9.5977
robot:
  footprint:
  - 0.9
  - 0.6
  start:
  - 7.3314
  - 1.4229
  - 83.7203
  goal:
  - 5.9969
  - 5.5759
  - 16.1829
fixed:
- id: wall_0
  center:
  - 2.7262
  - 4.0745
  size:
  - 5.4524
  - 0.1851
  yaw: 0.0
- id: wall_1
  center:
  - 8.1444
  - 4.0745
  size:
  - 3.1772
  - 0.1851
  yaw: 0.0
movable:
- id: wall_box
  center:
  - 5.9896
  - 3.5185
  size:
  - 1.0343
  - 0.9229
  - 0.7644
  yaw: 0.0
  mass: 22.2582
  friction: 0.4605
