"""The page's legend and a short how-to: what each colour and mark of the floor plan means,
drawn in the scene's own colours, and the five things an operator does."""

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

HOW_TO = (
    "**Run** starts the robots, **Pause** stops them, **Step** makes one decision step.",
    "**Click the floor** to drop a removable block (shift-click: a fixed post).",
    "**Click an obstacle** to remove it; set **click does** to `move` to move one.",
    "Watch **Rounds**: the rounds get shorter as the robots learn.",
    "Set **mode** to `evaluate` to see what they have learned, without learning on; in **Knowledge base**, "
    "**Load and evaluate** a ready-trained demo to see trained robots at once.",
)


def legend_markdown() -> str:
    marks = "<br/>".join(f"{swatch} {meaning}" for swatch, meaning in MARKS)
    steps = "\n".join(f"{i}. {line}" for i, line in enumerate(HOW_TO, start=1))
    return f"**What you see**<br/>{marks}\n\n**How to use it**\n\n{steps}"
