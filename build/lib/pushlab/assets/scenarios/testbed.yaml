# The paper's lab (section 7): a fixed-base arm and a mobile robot; the whole floor lies
# within the arm's reach; a removable block is dropped in the box's path.
name: testbed
description: "The paper's lab: a fixed-base arm and a mobile robot on a small floor, a block in the way."
arena: {width: 400, height: 300}
box: {width: 120, height: 80, x: 110, y: 100, angle_deg: 0}
goal: {x: 300, y: 220, tolerance: 25}
robots:
  - {name: arm, kind: arm, x: 200, y: 8, reach: 360}
  - {name: mobile, kind: mobile, x: 40, y: 100}
obstacles:
  - {kind: removable, shape: square, x: 215, y: 185, size: 24}
