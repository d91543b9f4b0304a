"""Genetic search of cooperation strategies (paper section 4.2, eqs. 3-5).

A strategy is (alpha_1, beta_1, F_1, ..., alpha_n, beta_n, F_n) with continuous genes,
plus the special sweep individual, which holds slot 0 of every generation.

The search itself is the compiled kernel of ``ga_kernel`` (the algorithm, with the equations
by number); this module holds its configuration, the constants of eqs. 4-5 and the faces the
decision maker calls. A push strategy is an (n, 9) float array, one row per robot: its genes
alpha (where the ray from the box centre meets the outline), beta (turn of the force off the
inward normal) and F, then the contact point, inward normal and force vector they give.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from .schema import ConfigError, bounded

SWEEP_SLOT = 0
N_GENES = 3  # per robot: alpha, beta, force, the first three entries of its row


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

    so M = sum k_j term_j / sum k_j lies in [0, 1]. The arithmetic is the kernel's
    (``ga_kernel.push_fitness``); this class holds its constants.
    """

    def __init__(self, config: GAConfig, n_robots: int, box_width: float, box_height: float):
        # Imported here, not at the top: the kernels bring numba, which `pushlab --help` must not load.
        from . import ga_kernel

        self.kernel = ga_kernel
        self.config = config
        self.n = n_robots
        self.box_width, self.box_height = float(box_width), float(box_height)
        total = sum(config.weights)
        self.k = tuple(w / total for w in config.weights)
        self.force_scale = n_robots * config.force_max
        self.torque_max = n_robots * config.force_max * 0.5 * math.hypot(box_width, box_height)
        self.area_max = box_width * box_height / (4.0 if n_robots == 2 else 1.0)

    def terms(self, goal_angle: float, obstacle_angle: float | None) -> np.ndarray:
        """The ``model`` array of the kernel for one goal and closest obstacle (angles in the
        box frame; ``obstacle_angle`` None when no obstacle is detected)."""
        sees = obstacle_angle is not None
        ox, oy = (math.cos(obstacle_angle), math.sin(obstacle_angle)) if sees else (0.0, 0.0)
        return np.array(
            [*self.k, self.force_scale, self.torque_max, self.area_max, self.config.torque_floor,
             math.cos(goal_angle), math.sin(goal_angle), ox, oy, 1.0 if sees else 0.0],
            dtype=np.float64,
        )  # fmt: skip

    def robot(self, alpha: float, beta: float, force: float) -> np.ndarray:
        """A robot's genes with its contact point, inward normal and force vector (9 floats)."""
        robot = np.empty(self.kernel.ROBOT_FIELDS)
        self.kernel.build_robot(robot, float(alpha), float(beta), float(force), self.box_width, self.box_height)
        return robot

    def strategy(self, genes: Iterable[Sequence[float]]) -> np.ndarray:
        """A push strategy (n, 9) from (alpha, beta, F) per robot."""
        return np.array([self.robot(*g) for g in genes])

    def push_fitness(self, strategy: np.ndarray, goal_angle: float, obstacle_angle: float | None) -> float:
        """M of eq. 5 for one push strategy (n, 9); angles in the box frame."""
        return float(self.kernel.push_fitness(np.ascontiguousarray(strategy, dtype=np.float64), self.terms(goal_angle, obstacle_angle)))

    def area(self, strategy: np.ndarray) -> float:
        """S of eq. 5 for one push strategy (n, 9)."""
        return float(self.kernel.contact_area(np.ascontiguousarray(strategy, dtype=np.float64)))

    def sweep_fitness(self, sweep_ok: bool) -> float:
        """Eq. 4 for the sweep individual: C when a removable obstacle is in the path, else 0."""
        return self.config.sweep_fitness if sweep_ok else 0.0


class GeneticSearch:
    """The GA of the paper's section 4.2 for a team of ``n_robots`` pushing a box of the given size."""

    def __init__(self, config: GAConfig, n_robots: int, box_width: float, box_height: float):
        self.config = config
        self.n = n_robots
        self.fitness = FitnessModel(config, n_robots, box_width, box_height)
        beta_max = math.radians(config.beta_max_deg)
        # Gene c of a robot (alpha, beta, F) lies in [low[c], low[c] + span[c]).
        self.low = np.array([-math.pi, -beta_max, config.force_min])
        self.span = np.array([2 * math.pi, 2 * beta_max, config.force_max - config.force_min])
        p = config.population
        self.n_kept = config.n_kept - 1  # push members kept by eq. 3, besides the sweep individual
        self.n_pairs = config.n_pairs
        self.n_mutated = min(int(round(config.mutation_rate * p)), p - 1)
        self._no_seed = np.zeros((n_robots, N_GENES))
        needed = self.fitness.kernel.uniforms_needed
        self._uniforms_for = {g: needed(p, n_robots, g, self.n_kept, self.n_pairs, self.n_mutated) for g in {1, config.max_generations}}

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
        cfg, model = self.config, self.fitness
        seed = self._no_seed if seed_genes is None else np.array(seed_genes, dtype=np.float64).reshape(self.n, N_GENES)
        sweep_fitness = model.sweep_fitness(sweep_ok)
        # Sweeping, when it scores C, reaches the threshold: the search ends after generation 1.
        cap = 1 if sweep_fitness >= cfg.fitness_threshold else int(cfg.max_generations)
        uniforms = DrawnAhead(rng, self._uniforms_for[cap])
        population = np.empty((cfg.population, self.n, model.kernel.ROBOT_FIELDS))  # a search's own: searches may overlap
        history, best, used = model.kernel.SEARCH(
            uniforms.numbers, model.terms(goal_angle, obstacle_angle), self.low, self.span, model.box_width, model.box_height,
            sweep_fitness, seed, seed_genes is not None, population,
            float(cfg.fitness_threshold), cap, self.n_kept, self.n_pairs, self.n_mutated,
        )  # fmt: skip
        uniforms.give_back(len(uniforms.numbers) - int(used))
        best = int(best)
        sweep = best == SWEEP_SLOT
        genes = np.zeros((self.n, N_GENES)) if sweep else population[best, :, :N_GENES].copy()
        return SearchResult(sweep=sweep, genes=genes, fitness=float(history[-1, best]), generations=len(history), history=history)


class DrawnAhead:
    """``count`` uniform numbers drawn from ``rng`` (``Generator.random``) before the search
    knows how many it needs; ``give_back`` then leaves ``rng`` where drawing only the used ones
    would have, so every later draw is the same as if the search had drawn as it went.

    With PCG64 (``np.random.default_rng``) each number is one step of the generator, which
    steps back; another bit generator is put back to its state before and draws the used
    ones again.
    """

    def __init__(self, rng: np.random.Generator, count: int):
        self.rng = rng
        self.steps_back = isinstance(rng.bit_generator, (np.random.PCG64, np.random.PCG64DXSM))
        self.before = None if self.steps_back else rng.bit_generator.state
        self.numbers = rng.random(count)

    def give_back(self, unused: int) -> None:
        if unused == 0:
            return
        bits = self.rng.bit_generator
        if self.steps_back:
            state = bits.state
            bits.advance(-unused % 2**128)  # advance() also drops a buffered 32-bit half: restored next
            stepped = bits.state
            stepped["has_uint32"], stepped["uinteger"] = state["has_uint32"], state["uinteger"]
            bits.state = stepped
        else:
            bits.state = self.before
            self.rng.random(len(self.numbers) - unused)
