# sequence-18000 (tools/gen_scenes.py, seed 18000) as the robot left it: a push went online onto the
# box's south face, stalled 4 cm / 6 deg from its target, and the robot stands 4.4 cm from the box,
# inside its 0.1 m margin, in a strip where it can turn only in a 9 cm window that keeps the margin
name: sequence-18000-cornered
description: 'sequence seed 18000. 3 rooms in a row. a 0.27 m wall with a 1.51 m doorway;
  box door1 (1.17 x 1.32 m) fills it, 10 cm clearance per side; a 0.23 m wall with
  a 1.48 m doorway; box door2 (0.68 x 1.34 m) fills it, 7 cm clearance per side. Witness:
  push door1 toward 0 deg by 2.10 m; then push door2 toward 0 deg by 1.90 m; then
  drive to the goal. witness-data: push(door1,0,2.1,0);push(door2,0,1.9,0);lane(3.5118,2.0517,5.182,2.0517);lane(8.7247,5.328,10.3549,5.328)'
bounds:
- 0.0
- 0.0
- 13.2065
- 8.0139
robot:
  footprint:
  - 0.9
  - 0.6
  start:
  - 6.8899
  - 0.9025
  - 96.132
  goal:
  - 11.5363
  - 3.2452
  - -40.069
fixed:
- id: wall_door1_0
  center:
  - 4.3469
  - 0.6483
  size:
  - 0.27
  - 1.2966
  yaw: 0.0
- id: wall_door1_1
  center:
  - 4.3469
  - 5.4103
  size:
  - 0.27
  - 5.2072
  yaw: 0.0
- id: wall_door2_0
  center:
  - 9.5398
  - 2.2934
  size:
  - 0.2301
  - 4.5868
  yaw: 0.0
- id: wall_door2_1
  center:
  - 9.5398
  - 7.0416
  size:
  - 0.2301
  - 1.9447
  yaw: 0.0
movable:
- id: door1
  center:
  - 7.1188
  - 2.0864
  size:
  - 1.1725
  - 1.3187
  - 0.6803
  yaw: 5.877
  mass: 24.7675
  friction: 0.6818
- id: door2
  center:
  - 9.5395
  - 5.3279
  size:
  - 0.6799
  - 1.3411
  - 0.6039
  yaw: 0.043
  mass: 15.5664
  friction: 0.5834
