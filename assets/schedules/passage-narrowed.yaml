# For paper-8b: a post dropped into the passage between the posts at (268, 339) and (396, 159),
# the way trained robots take, 40 steps into every round. It closes the passage's lower half;
# the box gets through the upper half or goes another way (`pushlab experiment inject`,
# docs/experiments.md#adaptation-to-an-injection).
description: "paper-8b: a post narrows the passage to the goal at step 40 of every round"
events:
  - {round: every, step: 40, action: add, kind: fixed, shape: circle, x: 350, y: 205, radius: 25}
