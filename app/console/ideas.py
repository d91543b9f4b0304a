"""The Ideas tab: the lab's ideas in plain words, with the numbers the lab is using now.

A student of a 90-minute lab reads what a state, an action, the reward, a Q value, Boltzmann
selection and tau, "sequential", the GA and the arbitrator are, each with the figures of the
config the lab runs (the live values of the **Parameters** folder where an operator can change
them) and this step's state drawn lit. The text is built from a snapshot alone, so the live
console and a replay say the same of the same step.
"""

from __future__ import annotations

import math

from .scene import GOAL, SECTOR_LIT
from .snapshot import Snapshot
from ...core.actions import SIDES
from ...core.arbitration import GA, RL

SEE_IDEAS = "What this means: the **Ideas** tab."
TAU_EXAMPLE_GAP = 1.0  # the Q gap the Boltzmann section works an example with


def ideas_markdown(snap: Snapshot) -> str:
    """The Ideas tab's text for ``snap``: short sections, each an idea with its numbers."""
    sections = (
        ("The state: what the learner sees", _state(snap)),
        ("An action: what one robot can do", _actions(snap)),
        ("The reward: what a step earns", _reward(snap)),
        ("A Q value: what a robot has learned", _q_value(snap)),
        ("Choosing: Boltzmann selection and tau", _boltzmann(snap)),
        (_team_heading(snap.algorithm), _team(snap)),
        ("The GA: a search for a cooperation strategy", _ga(snap)),
        ("The arbitrator: RL or GA, each step", _arbitrator(snap)),
    )
    return "\n\n".join(f"##### {heading}\n\n{body}" for heading, body in sections)


def _cells(count: int, lit: set[int], colour: tuple[int, int, int]) -> str:
    """A row of numbered cells, those in ``lit`` filled with ``colour``: a strip of the state."""
    cells = []
    for k in range(count):
        fill = f"background:rgb{colour};color:#fff;" if k in lit else "background:#eee;color:#777;"
        cells.append(
            f'<span style="display:inline-block;min-width:1.5em;margin:1px;padding:0 1px;text-align:center;'
            f'font-size:0.8em;border-radius:2px;{fill}">{k}</span>'
        )
    return "".join(cells)


def _state(snap: Snapshot) -> str:
    state = snap.config.state
    n_theta, n_sectors = state.n_theta, state.n_sectors
    width = 360 / n_theta
    reach = "the box's outline" if state.measured_from == "outline" else "the box's centre"
    walls = " Walls count as obstacles." if state.walls_are_obstacles else ""
    text = (
        f"The learner does not see the floor, only a **state**: the direction of the goal seen from the box, one of "
        f"**{n_theta} bins** of {width:g} deg (bin 0 along the box's long axis, counter-clockwise), and which of the "
        f"**{n_sectors} sectors** around the box ({360 / n_sectors:g} deg each) hold an obstacle within "
        f"**{state.detection_range:g}** units of {reach}.{walls} Each is a bit: 1 occupied, 0 free."
    )
    if snap.current_cell is None:
        return text + "\n\nNo state observed yet."
    theta_bin = snap.current_cell[0]
    occupied = [k for k, bit in enumerate(snap.sectors) if bit]
    code = sum(1 << k for k in occupied)
    near = f"sector{'s' if len(occupied) > 1 else ''} {', '.join(map(str, occupied))} occupied" if occupied else "no sector occupied"
    return (
        f"{text}\n\n"
        f"Now, goal bin {theta_bin} (about {theta_bin * width:.0f} deg):<br/>{_cells(n_theta, {theta_bin}, GOAL)}<br/>"
        f"{near}:<br/>{_cells(n_sectors, set(occupied), SECTOR_LIT)}<br/>"
        f"state number **{snap.state:,}** = bin {theta_bin} x 2^{n_sectors} + the sectors' bits read as a number ({code:,})."
    )


def _actions(snap: Snapshot) -> str:
    actions = snap.config.actions
    points = SIDES * len(actions.contact_fractions)
    pushes = len(snap.actions) - 2
    forces = " or ".join(f"{f:g}" for f in actions.forces)
    betas = (
        "pushed straight in"
        if actions.betas_deg == (0.0,)
        else f"at {', '.join(f'{b:g}' for b in actions.betas_deg)} deg off straight in"
    )
    sweep = "allowed now" if snap.sweep_ok else "not allowed now"
    return (
        f"A **push**: a contact point on a side of the box ({points} points: {len(actions.contact_fractions)} on each of its "
        f"{SIDES} sides) and a force ({forces}), {betas}: **{pushes} pushes**. "
        f"**Sweep**: a robot leaves the box and clears a removable block out of its path while the others hold; only "
        f"when such a block is in the path and a robot can sweep ({sweep}). **Hold**: wait in place. "
        f"**{len(snap.actions)} actions in all**; the Q tables' axes name them (`left mid high`: the left side, its middle, the high force)."
    )


def _reward(snap: Snapshot) -> str:
    distance = math.hypot(snap.goal[0] - snap.box[0], snap.goal[1] - snap.box[1])
    return (
        "Eq. 2: a step earns **how much closer the box came to the goal** during it, in units (distance before minus "
        "distance after). Moving away earns less than 0; standing still earns 0. "
        f"The last step earned **{snap.last_reward:+.2f}**; this round so far {snap.round_reward:+.1f}. The box is "
        f"{distance:.0f} from the goal; the round ends within {snap.goal_tolerance:g} of it."
    )


def _q_value(snap: Snapshot) -> str:
    eps, mu = snap.epsilon, snap.mu
    return (
        "**Q(s, a)**: how much reward a robot expects from taking action a in state s, counting what follows, the later "
        "the less. Tables start at 0 and keep only the states visited. After each step (eq. 1):\n\n"
        f"`Q <- (1 - {eps:g}) Q + {eps:g} (r + {mu:g} x best Q next)`: "
        f"r is the step's reward, the learning rate epsilon **{eps:g}**: how far Q moves towards what the step showed; the discount mu "
        f"**{mu:g}**: a reward one step later counts {mu:g} as much."
    )


def _boltzmann(snap: Snapshot) -> str:
    learning = snap.config.learning
    tau = snap.tau
    ratio = math.exp(min(TAU_EXAMPLE_GAP / tau, 700.0))
    floor_steps = math.log(learning.tau_min / tau) / math.log(learning.tau_decay) if tau > learning.tau_min and learning.tau_decay < 1 else 0
    falls = (
        f"falls x{learning.tau_decay:g} each step, to **{learning.tau_min:g}** at the lowest"
        + (f" (in about {floor_steps:,.0f} more steps)" if floor_steps >= 1 else " (reached)")
        if learning.tau_decay < 1
        else "stays there (tau_decay 1)"
    )
    return (
        "A robot does not always take its best action: it draws one, P(a) proportional to exp(Q(s, a) / tau). "
        "**Higher Q, likelier**; the temperature tau says by how much: high, the robots explore; low, they use what they learned. "
        f"**tau now {tau:.3f}**: an action with Q {TAU_EXAMPLE_GAP:g} higher is {_times(ratio)} as likely. "
        f"It starts at **{learning.tau0:g}** and {falls}."
    )


def _times(ratio: float) -> str:
    return f"{ratio:.1f} times" if ratio < 100 else f"{ratio:,.0f} times" if ratio < 1e9 else "overwhelmingly more"


def _team_heading(algorithm: str) -> str:
    return {"sequential": "Sequential: robot 2 chooses knowing robot 1's choice", "single": "Single: each robot on its own"}.get(
        algorithm, "Team: one table for the whole team"
    )


def _team(snap: Snapshot) -> str:
    names = [r.name for r in snap.robots]
    first, second = names[0], names[1] if len(names) > 1 else "robot 2"
    spot = "contact point" if snap.config.actions.exclusion == "location" else "exact push"
    why = "so two robots never fight over one spot: without it both may go for the same point, and one of them pushes nothing that step."
    n = len(snap.actions)
    if snap.algorithm == "sequential":
        return (
            f"Each step **{first}** chooses first, from Q1(s, a1). Then **{second}** chooses *knowing {first}'s choice*: "
            f"its table Q2(s, a1, a2) has a row for each of {first}'s {n} actions, and {first}'s {spot} is excluded "
            f"(dark grey in the Q tables tab), {why} {second} also learns what works *with* what {first} does."
            + (" Each further robot chooses knowing the choices of all before it." if len(names) > 2 else "")
        )
    if snap.algorithm == "single":
        return (
            f"Each robot chooses at the same time from its own table Q(s, a), knowing nothing of the other. Two robots "
            f"may claim the same contact point: the one already there keeps it, the other pushes nothing that step. "
            f"`sequential` lets {second} choose knowing {first}'s choice, with that spot excluded, which avoids it."
        )
    return (
        f"One joint table Q(s, a1, a2) for the team ({n} x {n} = {n * n} entries per state), over the pairs of actions "
        "that do not conflict: it never fights over a spot, but it has far more to learn, which is why the paper "
        "prefers `sequential`."
    )


def _ga(snap: Snapshot) -> str:
    ga = snap.config.ga
    k = ga.weights
    return (
        f"Each step the GA searches for a **cooperation strategy** for the state now: its genes are, for every robot, "
        f"where it pushes (an angle around the box), the force's direction (within +-{ga.beta_max_deg:g} deg) and its "
        f"size ({ga.force_min:g} to {ga.force_max:g}): any value, not only the {len(snap.actions) - 2} pushes; one "
        f"special individual is the sweep. {ga.population} individuals, up to {ga.max_generations} generations, "
        f"until the best fitness reaches {ga.fitness_threshold:g}.\n\n"
        f"**Fitness** (eq. 5, 0 to 1) rewards a strong net push (weight {k[0]:g}), pointing at the goal ({k[1]:g}), "
        f"turning the box little ({k[2]:g}), contact points spread apart ({k[3]:g}) and pushing away from the nearest "
        f"obstacle ({k[4]:g}). The sweep scores {ga.sweep_fitness:g} with a removable block in the path, else 0."
    )


def _arbitrator(snap: Snapshot) -> str:
    p = snap.rl_probability
    rl, ga = snap.counts.get(RL, 0), snap.counts.get(GA, 0)
    return (
        f"Both propose; **RL wins with probability {p:g}**, the GA otherwise ({1 - p:g}). RL knows what worked before, "
        "in states it has visited; the GA reasons from the forces in the state now, so it helps where the tables know "
        "nothing yet (a new state, a new obstacle). A GA step is credited to the nearest pushes in the Q tables, so "
        f"they learn from it too. This lab so far: RL {rl:,}, GA {ga:,}."
    )
