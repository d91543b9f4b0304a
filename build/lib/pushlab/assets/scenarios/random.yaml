# Fixed posts placed at random (the seed fixes where), removable blocks appearing now and then.
name: random
description: "Eight posts placed at random (the seed fixes where); removable blocks appear now and then."
arena: {width: 950, height: 700}
box: {width: 120, height: 80, x: 150, y: 120, angle_deg: 0}
goal: {x: 800, y: 580, tolerance: 25}
robots:
  - {name: r1, kind: mobile, x: 150, y: 55}
  - {name: r2, kind: mobile, x: 80, y: 120}
obstacles: []
random_obstacles: {count: 8, seed: 7}
dynamic: {removable_rate_per_1000_steps: 2}
