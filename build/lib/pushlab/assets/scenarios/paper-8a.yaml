# In the spirit of the paper's Fig. 8(a): the box first meets two posts with a passage
# between them, then a removable block and, before the goal, one more post.
name: paper-8a
description: "The paper's Fig. 8(a): two posts with a passage, a removable block, a post before the goal."
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 150, y: 120, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:                       # order = the sequence of sequential Q-learning
  - {name: r1, kind: mobile, x: 150, y: 55}
  - {name: r2, kind: mobile, x: 80, y: 120}
obstacles:
  - {kind: fixed, shape: circle, x: 250, y: 350, radius: 35}
  - {kind: fixed, shape: circle, x: 480, y: 290, radius: 35}
  - {kind: removable, shape: square, x: 590, y: 430, size: 30}
  - {kind: fixed, shape: circle, x: 700, y: 470, radius: 30}
