# In the spirit of the paper's Fig. 8(b), a more crowded floor: a passage between two posts,
# a post and a removable block on the straight line to the goal, a post ahead of the goal.
name: paper-8b
description: "The paper's Fig. 8(b), more crowded: the experiment's floor (posts, a removable block on the way)."
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 150, y: 120, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:
  - {name: r1, kind: mobile, x: 150, y: 55}
  - {name: r2, kind: mobile, x: 80, y: 120}
obstacles:
  - {kind: fixed, shape: circle, x: 268, y: 339, radius: 30}
  - {kind: fixed, shape: circle, x: 396, y: 159, radius: 30}
  - {kind: fixed, shape: circle, x: 490, y: 397, radius: 30}
  - {kind: removable, shape: square, x: 592, y: 433, size: 30}
  - {kind: fixed, shape: circle, x: 705, y: 439, radius: 25}
  - {kind: fixed, shape: circle, x: 750, y: 250, radius: 35}
  - {kind: fixed, shape: circle, x: 250, y: 560, radius: 30}
  - {kind: fixed, shape: circle, x: 480, y: 620, radius: 25}
