"""Genetic search of cooperation strategies (paper section 4.2, eqs. 3-5).

A strategy is (alpha_1, beta_1, F_1, ..., alpha_n, beta_n, F_n) with continuous genes,
plus the special sweep individual, which holds slot 0 of every generation.

A push strategy is held as one ``RobotPush`` per robot: the robot's three genes with the
contact point, inward normal and force vector they give, so fitness needs no trigonometry,
crossover and mutation rebuild only the robot whose genes they change, and its contact point
only when its alpha changed. The population is tiny
(p = 10), so the search works on plain Python floats (numpy's cost per call would outweigh
its arithmetic) and each generation draws its random numbers in one block. A RobotPush is
a plain tuple read by unpacking into its field names: as a NamedTuple (a tuple subclass,
built through a Python-level constructor) it made the whole search about 15% slower.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from .actions import contact_point
from .schema import ConfigError, bounded

SWEEP_SLOT = 0
# One robot's part of a push strategy, box frame: its genes alpha (where the ray from the box
# centre meets the outline), beta (turn of the force off the inward normal) and F, then its
# contact point (px, py), the inward normal there (nx, ny) and its force vector (fx, fy).
RobotPush = tuple[float, float, float, float, float, float, float, float, float]  # alpha, beta, force, px, py, nx, ny, fx, fy
Strategy = tuple[RobotPush, ...]  # one RobotPush per robot
SWEEP: Strategy = ()  # the sweep individual has no genes
N_GENES = 3  # per robot: alpha, beta, force, the first three entries of its RobotPush


@dataclass(frozen=True)
class GAConfig:
    """Genetic-algorithm parameters (paper section 6.1, with our readings in docs/paper.md)."""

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
        self.area = {1: _no_area, 2: _triangle_with_centre}.get(n_robots, _polygon_around_box)

    def robot(self, alpha: float, beta: float, force: float, contact: Sequence[float] | None = None) -> RobotPush:
        """A robot's genes with its contact point and force vector (inward normal turned by beta).

        ``contact``: (px, py, nx, ny) of this alpha, when a robot with the same alpha has it.
        """
        px, py, nx, ny = contact_point(alpha, self.box_width, self.box_height) if contact is None else contact
        fc, fs = force * math.cos(beta), force * math.sin(beta)
        return (alpha, beta, force, px, py, nx, ny, nx * fc - ny * fs, nx * fs + ny * fc)

    def push_fitness(self, robots: Strategy, goal_angle: float, obstacle_angle: float | None) -> float:
        """M of eq. 5 for one push strategy; angles in the box frame."""
        return self.scorer(goal_angle, obstacle_angle)(robots)

    def scorer(self, goal_angle: float, obstacle_angle: float | None) -> Callable[[Strategy], float]:
        """M of eq. 5 as a function of the push strategy, for one goal and closest obstacle.

        Angles in the box frame; ``obstacle_angle`` is None when no obstacle is detected. A
        search scores a few hundred strategies for the same state, hence the closure.
        """
        gx, gy = math.cos(goal_angle), math.sin(goal_angle)
        sees_obstacle = obstacle_angle is not None
        ox, oy = (math.cos(obstacle_angle), math.sin(obstacle_angle)) if sees_obstacle else (0.0, 0.0)
        k1, k2, k3, k4, k5 = self.k
        force_scale, torque_max, area_max = self.force_scale, self.torque_max, self.area_max
        floor, area = self.config.torque_floor, self.area

        def push_fitness(robots: Strategy) -> float:
            fx = fy = torque = 0.0
            for _, _, _, px, py, _, _, robot_fx, robot_fy in robots:
                fx += robot_fx
                fy += robot_fy
                torque += px * robot_fy - py * robot_fx
            net = math.hypot(fx, fy)
            t_goal, t_obstacle = 0.0, 1.0
            if net > 1e-9:
                t_goal = (1.0 + (fx * gx + fy * gy) / net) ** 2 / 4.0  # (1 + cos th)^2 / 4
                if sees_obstacle:
                    d = (1.0 + (fx * ox + fy * oy) / net) ** 2  # (1 + cos t)^2
                    t_obstacle = 1.0 if d <= 1.0 else 1.0 / d
            g = abs(torque) / torque_max
            t_torque = 1.0 if g <= floor else floor / g
            return (
                k1 * net / force_scale
                + k2 * t_goal
                + k3 * t_torque
                + k4 * area(robots) / area_max
                + k5 * t_obstacle
            )

        return push_fitness

    def sweep_fitness(self, sweep_ok: bool) -> float:
        """Eq. 4 for the sweep individual: C when a removable obstacle is in the path, else 0."""
        return self.config.sweep_fitness if sweep_ok else 0.0


def _triangle_with_centre(robots: Strategy) -> float:
    """S for two robots: the triangle of their contact points and the box centre."""
    (_, _, _, x0, y0, _, _, _, _), (_, _, _, x1, y1, _, _, _, _) = robots
    return 0.5 * abs(x0 * y1 - y0 * x1)


def _polygon_around_box(robots: Strategy) -> float:
    """S for three or more robots: the polygon of their contact points taken around the box."""
    ring = sorted((alpha % (2 * math.pi), px, py) for alpha, _, _, px, py, _, _, _, _ in robots)
    return 0.5 * abs(sum(x0 * y1 - x1 * y0 for (_, x0, y0), (_, x1, y1) in zip(ring, ring[1:] + ring[:1])))


def _no_area(robots: Strategy) -> float:
    return 0.0


class GeneticSearch:
    """The GA of the paper's section 4.2 for a team of ``n_robots`` pushing a box of the given size."""

    def __init__(self, config: GAConfig, n_robots: int, box_width: float, box_height: float):
        self.config = config
        self.n = n_robots
        self.n_genes = N_GENES * n_robots
        self.fitness = FitnessModel(config, n_robots, box_width, box_height)
        beta_max = math.radians(config.beta_max_deg)
        # Gene c of a robot (alpha, beta, F) lies in [low[c], low[c] + span[c]).
        self.low = (-math.pi, -beta_max, config.force_min)
        self.span = (2 * math.pi, 2 * beta_max, config.force_max - config.force_min)
        p = config.population
        self.n_kept = config.n_kept - 1  # push members kept by eq. 3, besides the sweep individual
        self.n_pairs = config.n_pairs
        self.n_mutated = min(int(round(config.mutation_rate * p)), p - 1)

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
        member of generation 1 (the paper's section 4.3: RL feeds GA).
        """
        cfg, model, p = self.config, self.fitness, self.config.population
        n_genes, n_kept, n_pairs, n_mutated = self.n_genes, self.n_kept, self.n_pairs, self.n_mutated
        low, span, robot = self.low, self.span, model.robot
        push_fitness = model.scorer(goal_angle, obstacle_angle)

        # Generation 1: the sweep individual, then p - 1 strategies with every gene uniform in its range.
        initial = rng.random((p - 1, self.n, N_GENES)) * span + low
        population = [SWEEP] + [tuple(itertools.starmap(robot, member)) for member in initial.tolist()]
        fitness = [model.sweep_fitness(sweep_ok)] + [push_fitness(s) for s in population[1:]]
        if seed_genes is not None:
            worst = min(range(1, p), key=fitness.__getitem__)
            population[worst] = tuple(itertools.starmap(robot, seed_genes))
            fitness[worst] = push_fitness(population[worst])
        history = [fitness]

        n_picks = n_kept + 2 * n_pairs
        while max(fitness) < cfg.fitness_threshold and len(history) < cfg.max_generations:
            # This generation's uniform numbers: the eq. 3 picks, one crossover cut per pair,
            # then (member, gene, new value) for each mutation.
            u = rng.random(n_picks + n_pairs + 3 * n_mutated).tolist()
            u_picks, u_cuts, u_mutations = u[:n_picks], u[n_picks : n_picks + n_pairs], u[n_picks + n_pairs :]

            # Eq. 3 over the push members: first the kept ones, then the parents. When the loop
            # runs, the sweep individual's fitness is 0 (C reaches the threshold), so this is
            # eq. 3 over the whole population.
            picks = [1 + i for i in proportional_picks(fitness[1:], u_picks)]
            kept, parents = picks[:n_kept], picks[n_kept:]
            children = [population[SWEEP_SLOT]] + [population[i] for i in kept]
            known = [fitness[SWEEP_SLOT]] + [fitness[i] for i in kept]  # None: not evaluated yet

            # Crossover: each pair of parents gives two children, cut at the same gene 1 .. 3n - 1.
            for k, u_cut in enumerate(u_cuts):
                mother, father = population[parents[2 * k]], population[parents[2 * k + 1]]
                cut = 1 + int(u_cut * (n_genes - 1))
                children += (self._crossover(mother, father, cut), self._crossover(father, mother, cut))
                known += (None, None)

            # Mutation: a fraction m of the push members, drawn without repeats, each get one gene
            # drawn anew in its range; only the robot owning that gene is rebuilt.
            unmutated = list(range(1, p))
            for k in range(0, 3 * n_mutated, 3):
                u_member, u_gene, u_value = u_mutations[k : k + 3]
                slot = unmutated.pop(int(u_member * len(unmutated)))
                i, c = divmod(int(u_gene * n_genes), N_GENES)  # robot i, its gene c
                robots = list(children[slot])
                genes = list(robots[i][:N_GENES])
                genes[c] = low[c] + span[c] * u_value
                robots[i] = robot(*genes) if c == 0 else robot(*genes, robots[i][3:7])  # alpha kept: same contact
                children[slot] = tuple(robots)
                known[slot] = None

            # Eqs. 4-5 for the new members only; the others carry their fitness over.
            population = children
            fitness = [push_fitness(s) if f is None else f for s, f in zip(children, known)]
            history.append(fitness)

        best = max(range(p), key=fitness.__getitem__)
        if best == SWEEP_SLOT:
            genes = np.zeros((self.n, N_GENES))
        else:
            genes = np.array([r[:N_GENES] for r in population[best]])
        return SearchResult(
            sweep=best == SWEEP_SLOT,
            genes=genes,
            fitness=fitness[best],
            generations=len(history),
            history=np.array(history),
        )

    def _crossover(self, first: Strategy, second: Strategy, cut: int) -> Strategy:
        """One-point crossover: the genes of ``first`` before gene ``cut``, those of ``second`` from it on.

        Robots on either side of the cut are reused whole; only a robot split by it is rebuilt,
        with the contact point of ``first``'s robot (its alpha comes first).
        """
        i, c = divmod(cut, N_GENES)
        if c == 0:
            return first[:i] + second[i:]
        split = self.fitness.robot(*first[i][:c], *second[i][c:N_GENES], first[i][3:7])
        return first[:i] + (split,) + second[i + 1 :]


def proportional_picks(fitness: Sequence[float], uniforms: Iterable[float]) -> list[int]:
    """Eq. 3: one index per uniform number, index i drawn with probability fitness(i) / sum_j fitness(j).

    When every fitness is 0 the rule is undefined and every index is equally likely.
    """
    cumulative = list(itertools.accumulate(fitness))
    total = cumulative[-1]
    if total <= 0.0:
        cumulative, total = list(range(1, len(fitness) + 1)), float(len(fitness))
    last = len(fitness) - 1  # u * total may round up to total
    return [bisect.bisect_right(cumulative, u * total, 0, last) for u in uniforms]
