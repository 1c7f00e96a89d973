# Drawn by tools/gen_scenes.py --families goal_covered --seed 16008 (kept as a file: the generator may change).
name: goal_covered-16008
description: 'goal_covered seed 16008. One room; box goal_box (1.38 x 1.00 m, yaw 83 deg) stands on the robot goal.
  Witness: push goal_box toward -173 deg by 1.30 m; then drive to the goal. witness-data: push(goal_box,-173.354,1.3,0)'
bounds: [0.0, 0.0, 6.2163, 6.2337]
robot:
  footprint: [0.9, 0.6]
  start: [0.8636, 4.7777, -8.0667]
  goal: [2.201, 0.8234, 134.1126]
fixed:
- id: pillar1
  center: [3.9545, 2.6003]
  size: [0.4114, 0.4114]
  yaw: 0.0
movable:
- id: goal_box
  center: [2.1096, 0.9415]
  size: [1.3837, 0.9955, 0.5453]
  yaw: 6.6456
  mass: 18.8196
  friction: 0.5013
