# Drawn by tools/gen_scenes.py --families wide_gap --seed 7000 (kept as a file: the generator may change).
name: wide_gap-7000
description: 'wide_gap seed 7000. Two rooms; the wall between them has a 3.43 m gap filled by 3 boxes side by side
  (1.28, 0.96, 0.99 m wide). Witness: push gap_box1 toward 90 deg by 1.90 m; then drive to the goal. witness-data:
  push(gap_box1,90,1.9,0)'
bounds: [0.0, 0.0, 9.7137, 9.4364]
robot:
  footprint: [0.9, 0.6]
  start: [0.9093, 4.0636, 31.8861]
  goal: [5.7056, 8.6234, -15.71]
fixed:
- id: wall_0
  center: [2.551, 4.9501]
  size: [5.1019, 0.238]
  yaw: 0.0
- id: wall_1
  center: [9.122, 4.9501]
  size: [1.1834, 0.238]
  yaw: 0.0
movable:
- id: gap_box1
  center: [5.817, 4.9501]
  size: [1.2825, 0.6769, 0.6013]
  yaw: 0.0
  mass: 12.4149
  friction: 0.5127
- id: gap_box2
  center: [6.9645, 4.9501]
  size: [0.9571, 0.8109, 0.4816]
  yaw: 0.0
  mass: 13.2034
  friction: 0.4344
- id: gap_box3
  center: [7.9614, 4.9501]
  size: [0.9901, 1.2963, 0.7617]
  yaw: 0.0
  mass: 7.563
  friction: 0.393
