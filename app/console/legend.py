"""The page's legend and a short how-to: what each colour and mark of the floor plan means,
drawn in the scene's own colours, and what an operator does: in the live console, or in a
replay, whose controls are others."""

from __future__ import annotations

from .scene import BOX, FIXED_POST, FORCE, GOAL, REMOVABLE_BLOCK, ROBOT, SECTOR_LIT, TRAIL


def _swatch(rgb: tuple[int, int, int], round_: bool = False) -> str:
    radius = "50%" if round_ else "2px"
    return (
        f'<span style="display:inline-block;width:0.9em;height:0.9em;border-radius:{radius};'
        f'vertical-align:-0.1em;background:rgb{rgb}"></span>'
    )


MARKS = (
    (_swatch(BOX), "the box, pushed to the goal"),
    (_swatch(ROBOT["mobile"], True), "a mobile robot (teal: a fixed-base arm)"),
    (_swatch(FIXED_POST, True), "a fixed post: the box must go around it"),
    (_swatch(REMOVABLE_BLOCK), "a removable block: a robot can sweep it away"),
    (_swatch(GOAL, True), "the goal; its ring: how close the box must come"),
    (_swatch(SECTOR_LIT), "a lit sector: an obstacle near the box on that side (the state)"),
    (_swatch(FORCE), "an arrow: a robot's push, its length the force"),
    (_swatch(TRAIL), "a line: the box's trail; the grey circle: how far it looks"),
)

# What evaluate mode does, as the code does it (live.py, ``_next_learner``): said the same in docs/console.md.
EVALUATE = (
    "Set **mode** to `evaluate` to see what they have learned: every round starts again from the knowledge base "
    "(the tables as they were when you chose evaluate, or one loaded). Within a round the robots still learn, as in "
    "train; the next round forgets it and starts from the knowledge base again. In **Knowledge base**, "
    "**Load and evaluate** a ready-trained demo to see trained robots at once."
)

HOW_TO = (
    "**Run** starts the robots, **Pause** stops them, **Step** makes one decision step.",
    "**Click the floor** to drop a removable block (shift-click: a fixed post).",
    "**Click an obstacle** to remove it; set **click does** to `move` to move one.",
    "Watch **Rounds**: the rounds get shorter as the robots learn.",
    EVALUATE,
)

REPLAY_HOW_TO = (
    "**Play** plays the recording at the **steps/s** set, **Pause** stops it; **Step back** and **Step** go one "
    "decision step back or on.",
    "The slider **step (of all rounds)** jumps to any recorded step; **round (as recorded)** to the first step of a round.",
    "The floor is as it was recorded: a click on it changes nothing, and nothing here changes the recording.",
    "**Q tables** shows the tables as each step's decision saw them; **Rounds**, the rounds finished before this step.",
)


def legend_markdown(*, replay: bool = False) -> str:
    """The Legend tab's text; ``replay``: with a replay's how-to instead of the live console's."""
    marks = "<br/>".join(f"{swatch} {meaning}" for swatch, meaning in MARKS)
    steps = "\n".join(f"{i}. {line}" for i, line in enumerate(REPLAY_HOW_TO if replay else HOW_TO, start=1))
    heading = "How to use the replay" if replay else "How to use it"
    return f"**What you see**<br/>{marks}\n\n**{heading}**\n\n{steps}"
