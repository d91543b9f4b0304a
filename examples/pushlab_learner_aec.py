"""PushLab's own sequential Q-learner driving the AEC environment, robot by robot, as the
paper's sequence has it: each robot draws its action knowing its predecessors' (the
``predecessors`` and ``action_mask`` of its observation), and after the world step the tables
learn from the shared reward (eq. 1).

Every round it plays is the round ``pushlab run`` plays with the GA switched off, for the same
seed, so that the two commands below write the same ``rounds.csv``:

    python examples/pushlab_learner_aec.py --scenario open --rounds 3 --seed 0 --out runs/aec
    pushlab run --scenario open --rounds 3 --seed 0 --set arbitration.rl_probability=1 --out runs/run

(With the GA on they part: the GA's pushes are continuous, not among the 26 actions.)
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import pushlab.env
from pushlab.core.decision import DecisionMaker


def play(scenario: str, rounds: int, seed: int) -> list[tuple[int, int, float, bool]]:
    """(round, steps, total reward, reached the goal) of each round, each from empty tables as ``pushlab run`` plays them."""
    env = pushlab.env.env(scenario=scenario)
    raw = env.unwrapped
    agents = raw.possible_agents
    rows = []
    for r in range(rounds):
        env.reset(seed=seed if r == 0 else None)
        episode = raw.episode
        sweep = episode.actions.sweep
        # PushLab's learner, drawing from the stream its own decision maker would in this round.
        box = episode.scenario.box
        learner = DecisionMaker(episode.config, episode.robots, box.width, box.height, seed=episode.decision_seed, algorithm="sequential").learner
        pending = None  # (state, joint action) of the step just executed, to learn from
        chosen: tuple[int, ...] = ()
        steps, total, success = 0, 0.0, False
        for agent in env.agent_iter():
            obs, reward, terminated, truncated, _ = env.last()
            i = agents.index(agent)
            if i == 0 and pending is not None:
                state, joint = pending
                blocked = tuple(env.unwrapped.infos[a]["blocked"] for a in agents)
                learner.update(state, learner.credit(joint, blocked), reward, int(obs["state"]), bool(obs["action_mask"][sweep]))
                learner.end_step()
                steps, total, pending = steps + 1, total + reward, None
            if terminated or truncated:
                success = terminated
                env.step(None)
                continue
            if i == 0:
                chosen = ()
            chosen += (learner.choose(i, int(obs["state"]), chosen, bool(obs["action_mask"][sweep])),)
            if i == len(agents) - 1:
                pending = (int(obs["state"]), chosen)
            env.step(chosen[-1])
        rows.append((r, steps, total, success))
    env.close()
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="open")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="folder for rounds.csv")
    args = parser.parse_args()
    rows = play(args.scenario, args.rounds, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "rounds.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["round", "steps", "total_reward", "success"])
        writer.writerows([r, steps, f"{total:.6f}", int(success)] for r, steps, total, success in rows)
    for r, steps, total, success in rows:
        print(f"round {r}: {steps} steps, reward {total:.1f}, {'at the goal' if success else 'not at the goal'}")


if __name__ == "__main__":
    main()
