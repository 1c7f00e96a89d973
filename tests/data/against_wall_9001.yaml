# tools/gen_scenes.py against_wall seed 9001, drawn before its witnesses had to be held by a wall
# (an off-centre push slides a box only along a wall beside it); kept as drawn: the planner once
# failed on it (tests/test_planning_families.py)
name: against_wall-9001
description: 'against_wall seed 9001. Two rooms; the wall between them has a 1.24
  m doorway; box wall_box (1.23 x 0.93 m) stands pressed against the wall in front
  of it on the start side. Witness: push wall_box toward 180 deg by 1.10 m (robot
  line 0.08 m off the box centre); then drive to the goal. witness-data: push(wall_box,180,1.1,0.0808);lane(4.6042,4.3706,4.6042,5.924)'
bounds:
- 0.0
- 0.0
- 9.7402
- 11.9854
robot:
  footprint:
  - 0.9
  - 0.6
  start:
  - 6.4382
  - 0.9259
  - 130.0393
  goal:
  - 5.2017
  - 8.7251
  - -61.6562
fixed:
- id: wall_0
  center:
  - 1.9927
  - 5.1473
  size:
  - 3.9854
  - 0.1533
  yaw: 0.0
- id: wall_1
  center:
  - 7.4816
  - 5.1473
  size:
  - 4.5173
  - 0.1533
  yaw: 0.0
movable:
- id: wall_box
  center:
  - 4.5462
  - 4.4513
  size:
  - 0.9279
  - 1.2346
  - 0.5395
  yaw: 0.0
  mass: 20.8561
  friction: 0.3581
