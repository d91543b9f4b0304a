# An empty floor: the box, two robots and the goal.
name: open
description: "An empty floor: the box, two mobile robots and the goal."
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 150, y: 120, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:
  - {name: r1, kind: mobile, x: 150, y: 55}
  - {name: r2, kind: mobile, x: 80, y: 120}
obstacles: []
