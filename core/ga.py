"""Genetic search of cooperation strategies (SPEC 5, paper section 4.2, eqs. 3-5).

A strategy is (alpha_1, beta_1, F_1, ..., alpha_n, beta_n, F_n) with continuous genes,
plus the special sweep individual, which holds slot 0 of every generation.

The population is tiny (p = 10) and a search runs up to 30 generations, so the cost is
per-operation overhead, not arithmetic: the search works on plain Python floats, draws
all its random numbers in one block, carries each member's fitness along instead of
recomputing it, and keeps each robot's contact point and force vector with its genes so
that only what crossover or mutation changed is computed again.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from core.actions import contact_point
from core.schema import ConfigError, bounded

SWEEP_SLOT = 0
# A robot's part of a strategy: its genes, then its contact point and force in the box frame.
RobotPush = tuple[float, float, float, float, float, float, float]  # alpha, beta, F, px, py, fx, fy


@dataclass(frozen=True)
class GAConfig:
    """Genetic-algorithm parameters (paper section 6.1, with our readings marked in SPEC 5)."""

    population: int = bounded(ge=4, le=1000, doc="p, individuals per generation, the sweep individual included")
    crossover_fraction: float = bounded(gt=0, lt=1, doc="eta, fraction of the population replaced by crossover")
    mutation_rate: float = bounded(ge=0, le=1, doc="m, fraction of the new population mutated (paper's 'M = 0.5')")
    sweep_fitness: float = bounded(gt=0, doc="C, fitness of sweeping when a removable obstacle is in the path")
    weights: tuple[float, ...] = bounded(ge=0, min_len=5, doc="k1 .. k5 of eq. 5")
    fitness_threshold: float = bounded(gt=0, doc="stop once the best fitness reaches this")
    max_generations: int = bounded(ge=1, le=10000, doc="cap on generations per search")
    beta_max_deg: float = bounded(ge=0, lt=90, doc="genes beta lie in [-beta_max, beta_max]")
    force_min: float = bounded(ge=0, doc="genes F lie in [force_min, force_max]")
    force_max: float = bounded(gt=0, doc="upper end of F, also the scale of |F| in eq. 5")
    torque_floor: float = bounded(gt=0, le=1, doc="torque (as a fraction of n F_max R) at and below which 1/|G| scores 1")

    def validate(self) -> None:
        if len(self.weights) != 5:
            raise ConfigError("weights", f"must have exactly 5 entries (k1 .. k5), got {len(self.weights)}")
        if sum(self.weights) <= 0:
            raise ConfigError("weights", f"must not all be 0, got {list(self.weights)}")
        if self.force_min >= self.force_max:
            raise ConfigError("force_min", f"must be < force_max ({self.force_max:g}), got {self.force_min:g}")
        if self.n_pairs < 1:
            raise ConfigError("crossover_fraction", f"gives no crossover pair for population {self.population}, got {self.crossover_fraction:g}")
        if self.n_kept < 2:
            raise ConfigError("crossover_fraction", f"leaves fewer than 2 kept members, got {self.crossover_fraction:g}")

    @property
    def n_pairs(self) -> int:
        """eta p / 2 pairs of offspring per generation."""
        return int(round(self.crossover_fraction * self.population / 2))

    @property
    def n_kept(self) -> int:
        """(1 - eta) p members carried over, the sweep individual among them."""
        return self.population - 2 * self.n_pairs


@dataclass(frozen=True)
class SearchResult:
    """The outcome of one search: the fittest individual and the history of the population."""

    sweep: bool
    genes: np.ndarray  # (n, 3): alpha, beta, F per robot; unused when sweep
    fitness: float
    generations: int
    history: np.ndarray  # (generations, p): fitness of every individual, slot 0 the sweep individual

    def moves(self) -> tuple[tuple[float, float, float], ...]:
        return tuple((float(a), float(b), float(f)) for a, b, f in self.genes)


class FitnessModel:
    """Eqs. 4-5, each term of eq. 5 scaled into [0, 1]:

    - |F| / (n F_max)
    - (1 + cos th)^2 / 4, th between net force and goal direction (0 when there is no net force)
    - min(1, g0 / g), g = |G| / (n F_max R) the torque as a fraction of its largest possible
      value (R: box half-diagonal), g0 = ``torque_floor``
    - S / S_max: for n = 2 the triangle of the two contact points and the box centre
      (S_max = w h / 4, two adjacent corners); for n >= 3 the polygon of the contact points
      taken around the box (S_max = w h); 0 for one robot
    - min(1, 1 / (1 + cos t)^2), t between net force and the closest detected obstacle
      (1 when none is detected or there is no net force)

    so M = sum k_j term_j / sum k_j lies in [0, 1].
    """

    def __init__(self, config: GAConfig, n_robots: int, box_width: float, box_height: float):
        self.config = config
        self.n = n_robots
        self.box_width, self.box_height = box_width, box_height
        total = sum(config.weights)
        self.k = tuple(w / total for w in config.weights)
        self.force_scale = n_robots * config.force_max
        self.torque_max = n_robots * config.force_max * 0.5 * math.hypot(box_width, box_height)
        self.area_max = box_width * box_height / (4.0 if n_robots == 2 else 1.0)

    def robot(self, alpha: float, beta: float, force: float) -> RobotPush:
        """A robot's genes with its contact point and force vector (inward normal turned by beta)."""
        px, py, nx, ny = contact_point(alpha, self.box_width, self.box_height)
        cb, sb = math.cos(beta), math.sin(beta)
        return (alpha, beta, force, px, py, force * (nx * cb - ny * sb), force * (nx * sb + ny * cb))

    def push_fitness(self, robots: Sequence[RobotPush], goal_angle: float, obstacle_angle: float | None) -> float:
        """M of eq. 5 for one push strategy; angles in the box frame."""
        return self._push_fitness(robots, math.cos(goal_angle), math.sin(goal_angle), _direction(obstacle_angle))

    def _push_fitness(self, robots: Sequence[RobotPush], goal_c: float, goal_s: float, obstacle) -> float:
        fx = fy = torque = 0.0
        for r in robots:
            fx += r[5]
            fy += r[6]
            torque += r[3] * r[6] - r[4] * r[5]
        net = math.hypot(fx, fy)
        t_goal, t_obstacle = 0.0, 1.0
        if net > 1e-9:
            t_goal = (1.0 + (fx * goal_c + fy * goal_s) / net) ** 2 / 4.0
            if obstacle is not None:
                d = (1.0 + (fx * obstacle[0] + fy * obstacle[1]) / net) ** 2
                t_obstacle = 1.0 if d <= 1.0 else 1.0 / d
        g = abs(torque) / self.torque_max
        floor = self.config.torque_floor
        t_torque = 1.0 if g <= floor else floor / g
        k1, k2, k3, k4, k5 = self.k
        return (
            k1 * net / self.force_scale
            + k2 * t_goal
            + k3 * t_torque
            + k4 * self._area(robots) / self.area_max
            + k5 * t_obstacle
        )

    def _area(self, robots: Sequence[RobotPush]) -> float:
        if self.n == 2:
            (_, _, _, x0, y0, _, _), (_, _, _, x1, y1, _, _) = robots
            return 0.5 * abs(x0 * y1 - y0 * x1)
        if self.n == 1:
            return 0.0
        ring = sorted(robots, key=lambda r: r[0] % (2 * math.pi))
        return 0.5 * abs(sum(a[3] * b[4] - b[3] * a[4] for a, b in zip(ring, ring[1:] + ring[:1])))

    def sweep_fitness(self, sweep_ok: bool) -> float:
        """Eq. 4 for the sweep individual: C when a removable obstacle is in the path, else 0."""
        return self.config.sweep_fitness if sweep_ok else 0.0


def _direction(angle: float | None) -> tuple[float, float] | None:
    return None if angle is None else (math.cos(angle), math.sin(angle))


class GeneticSearch:
    """The GA of SPEC 5 for a team of ``n_robots`` pushing a box of the given size."""

    def __init__(self, config: GAConfig, n_robots: int, box_width: float, box_height: float):
        self.config = config
        self.n = n_robots
        self.fitness = FitnessModel(config, n_robots, box_width, box_height)
        beta_max = math.radians(config.beta_max_deg)
        self.low = (-math.pi, -beta_max, config.force_min)
        self.span = (2 * math.pi, 2 * beta_max, config.force_max - config.force_min)
        p = config.population
        self.n_mutated = min(int(round(config.mutation_rate * p)), p - 1)
        per_generation = (config.n_kept - 1) + 3 * config.n_pairs + 3 * self.n_mutated
        self._draws = (p - 1) * n_robots * 3 + (config.max_generations - 1) * per_generation

    def search(
        self,
        rng: np.random.Generator,
        *,
        goal_angle: float,
        obstacle_angle: float | None,
        sweep_ok: bool,
        seed_genes: Sequence[Sequence[float]] | None = None,
    ) -> SearchResult:
        """One search for the current world state (angles in the box frame).

        ``seed_genes``, RL's proposal as (alpha, beta, F) per robot, replaces the worst random
        member of generation 1 (SPEC 6: RL feeds GA).
        """
        cfg, n, model = self.config, self.n, self.fitness
        p, kept, pairs, n_genes, n_mutated = cfg.population, cfg.n_kept, cfg.n_pairs, 3 * n, self.n_mutated
        low, span, make = self.low, self.span, model.robot
        gc, gs, obstacle = math.cos(goal_angle), math.sin(goal_angle), _direction(obstacle_angle)
        push_fitness = model._push_fitness
        u = iter(rng.random(self._draws).tolist())
        pop = [()] + [
            tuple(make(*(low[c] + span[c] * next(u) for c in range(3))) for _ in range(n)) for _ in range(p - 1)
        ]
        fit = [model.sweep_fitness(sweep_ok)] + [push_fitness(ind, gc, gs, obstacle) for ind in pop[1:]]
        if seed_genes is not None:
            worst = min(range(1, p), key=fit.__getitem__)
            pop[worst] = tuple(make(*genes) for genes in seed_genes)
            fit[worst] = push_fitness(pop[worst], gc, gs, obstacle)
        history = [fit]
        while max(fit) < cfg.fitness_threshold and len(history) < cfg.max_generations:
            # The sweep individual keeps slot 0; when the loop runs its fitness is 0 (C reaches
            # the threshold), so drawing over the push members alone is eq. 3 over all of them.
            picks = [1 + i for i in proportional_picks(fit[1:], (next(u) for _ in range(kept - 1 + 2 * pairs)))]
            new_pop = [pop[0]] + [pop[i] for i in picks[: kept - 1]]
            new_fit = [fit[0]] + [fit[i] for i in picks[: kept - 1]]
            for j in range(kept - 1, kept - 1 + 2 * pairs, 2):
                mother, father = pop[picks[j]], pop[picks[j + 1]]
                cut = 1 + int(next(u) * (n_genes - 1))
                new_pop += (_crossover(mother, father, cut, make), _crossover(father, mother, cut, make))
                new_fit += (-1.0, -1.0)  # evaluated below, after mutation
            # Mutation: a fraction m of the push members (distinct, by a partial shuffle) each get
            # one gene drawn anew.
            slots = list(range(1, p))
            for j in range(n_mutated):
                k = j + int(next(u) * (p - 1 - j))
                slots[j], slots[k] = slots[k], slots[j]
                slot = slots[j]
                robot, c = divmod(int(next(u) * n_genes), 3)
                member = new_pop[slot]
                genes = list(member[robot][:3])
                genes[c] = low[c] + span[c] * next(u)
                new_pop[slot] = member[:robot] + (make(*genes),) + member[robot + 1 :]
                new_fit[slot] = -1.0
            for slot in range(1, p):
                if new_fit[slot] < 0.0:
                    new_fit[slot] = push_fitness(new_pop[slot], gc, gs, obstacle)
            pop, fit = new_pop, new_fit
            history.append(fit)
        best = max(range(p), key=fit.__getitem__)
        genes = np.array([r[:3] for r in pop[best]]) if best != SWEEP_SLOT else np.zeros((n, 3))
        return SearchResult(
            sweep=best == SWEEP_SLOT,
            genes=genes,
            fitness=fit[best],
            generations=len(history),
            history=np.array(history),
        )


def proportional_picks(fitness: Sequence[float], uniforms: Iterable[float]) -> list[int]:
    """Eq. 3: one index per uniform number, index i drawn with probability fitness(i) / sum_j fitness(j).

    When every fitness is 0 the rule is undefined and every index is equally likely.
    """
    cumulative = list(itertools.accumulate(fitness))
    total = cumulative[-1]
    if total <= 0.0:
        cumulative, total = list(range(1, len(fitness) + 1)), float(len(fitness))
    last = len(fitness) - 1
    return [min(bisect.bisect_right(cumulative, u * total), last) for u in uniforms]


def _crossover(first: tuple, second: tuple, cut: int, make) -> tuple:
    """One-point crossover of two gene vectors at gene ``cut``; a robot split by the cut is rebuilt."""
    robot, c = divmod(cut, 3)
    head, tail = first[:robot], second[robot + (c > 0) :]
    if c == 0:
        return head + tail
    mixed = first[robot][:c] + second[robot][c:3]
    return head + (make(*mixed),) + tail
