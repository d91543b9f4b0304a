"""The genetic search of the paper's section 4.2 (eqs. 3-5) as a compiled kernel.

A population is a float array of shape (p, n, 9): for individual s and robot i,
``population[s, i]`` holds its genes alpha, beta, F (``ALPHA``, ``BETA``, ``FORCE``), then the
contact point (px, py), the inward normal there (nx, ny) and its force vector (fx, fy) that
those genes give, box frame; slot 0 is the sweep individual, which has no genes. Fitness
reads the derived columns, so it needs no trigonometry.

The search reads its uniform numbers from one array, in the order it has always drawn them
from the caller's ``np.random.Generator``: the first generation's genes as a (p - 1, n, 3)
block, then one block per later generation (the eq. 3 picks, one crossover cut per pair,
then member, gene and new value of each mutation). The caller draws enough for the
generation cap and gives back what the search did not use (``GeneticSearch.search``): a
Generator handed to a kernel costs more to pass in (about 15 us) than the search itself.

``model``, the terms of eqs. 4-5 for one search, is a float array indexed by the constants
below (``FitnessModel.terms`` builds it).
"""

from __future__ import annotations

import math

import numpy as np

from .actions import contact_point as _contact_point
from .compiled import Announced, kernel

ALPHA, BETA, FORCE, PX, PY, NX, NY, FX, FY = range(9)
ROBOT_FIELDS = 9
N_GENES = 3  # per robot: alpha, beta, force
# The entries of ``model``: the weights k1 .. k5 of eq. 5 scaled to sum 1, the scales of the
# force, torque and area terms, the torque floor, the goal direction (cos, sin), the closest
# obstacle's direction (cos, sin) and 1.0 when an obstacle is detected (else 0.0).
K1, K2, K3, K4, K5, FORCE_SCALE, TORQUE_MAX, AREA_MAX, TORQUE_FLOOR, GX, GY, OX, OY, SEES_OBSTACLE = range(14)
MODEL_TERMS = 14

contact_point = kernel(_contact_point)  # the same function as actions.contact_point, compiled


@kernel
def build_robot(robot, alpha, beta, force, width, height):
    """Writes a robot's genes and what they give into ``robot`` (9 floats): the contact point
    and inward normal of ``alpha``, and the force F along the normal turned by ``beta``."""
    px, py, nx, ny = contact_point(alpha, width, height)
    fc, fs = force * math.cos(beta), force * math.sin(beta)
    robot[ALPHA], robot[BETA], robot[FORCE] = alpha, beta, force
    robot[PX], robot[PY], robot[NX], robot[NY] = px, py, nx, ny
    robot[FX], robot[FY] = nx * fc - ny * fs, nx * fs + ny * fc


@kernel
def contact_area(strategy):
    """S of eq. 5: 0 for one robot; for two the triangle of their contact points and the box
    centre; for three or more the polygon of the contact points taken around the box."""
    n = strategy.shape[0]
    if n == 1:
        return 0.0
    if n == 2:
        return 0.5 * abs(strategy[0, PX] * strategy[1, PY] - strategy[0, PY] * strategy[1, PX])
    ring = np.argsort(strategy[:, ALPHA] % (2 * math.pi))
    twice = 0.0
    for k in range(n):
        a, b = ring[k], ring[(k + 1) % n]
        twice += strategy[a, PX] * strategy[b, PY] - strategy[b, PX] * strategy[a, PY]
    return 0.5 * abs(twice)


@kernel
def push_fitness(strategy, model):
    """M of eq. 5 for one push strategy (n, 9), each term scaled into [0, 1] (FitnessModel)."""
    fx = fy = torque = 0.0
    for i in range(strategy.shape[0]):
        fx += strategy[i, FX]
        fy += strategy[i, FY]
        torque += strategy[i, PX] * strategy[i, FY] - strategy[i, PY] * strategy[i, FX]
    net = math.sqrt(fx * fx + fy * fy)
    t_goal, t_obstacle = 0.0, 1.0
    if net > 1e-9:
        # Squares as products: x ** 2 would be pow(x, 2) in Python but x * x compiled.
        towards_goal = 1.0 + (fx * model[GX] + fy * model[GY]) / net  # 1 + cos th
        t_goal = towards_goal * towards_goal / 4.0
        if model[SEES_OBSTACLE] != 0.0:
            towards_obstacle = 1.0 + (fx * model[OX] + fy * model[OY]) / net  # 1 + cos t
            d = towards_obstacle * towards_obstacle
            t_obstacle = 1.0 if d <= 1.0 else 1.0 / d
    g = abs(torque) / model[TORQUE_MAX]
    floor = model[TORQUE_FLOOR]
    t_torque = 1.0 if g <= floor else floor / g
    return (
        model[K1] * net / model[FORCE_SCALE]
        + model[K2] * t_goal
        + model[K3] * t_torque
        + model[K4] * contact_area(strategy) / model[AREA_MAX]
        + model[K5] * t_obstacle
    )


@kernel
def cumulate(fitness, cumulative):
    """The running sums of ``fitness`` into ``cumulative``, for eq. 3; returns their total.

    When every fitness is 0 the rule is undefined and every index is equally likely: the
    sums are then 1, 2, 3, ...
    """
    total = 0.0
    for i in range(len(fitness)):
        total += fitness[i]
        cumulative[i] = total
    if total <= 0.0:
        for i in range(len(fitness)):
            cumulative[i] = i + 1.0
        total = float(len(fitness))
    return total


@kernel
def proportional_pick(cumulative, total, u):
    """Eq. 3 for one uniform number ``u``: index i with probability fitness(i) / sum_j fitness(j)."""
    last = len(cumulative) - 1  # u * total may round up to total
    x, j = u * total, 0
    while j < last and cumulative[j] <= x:  # bisect_right over the running sums
        j += 1
    return j


@kernel
def proportional_picks(fitness, uniforms):
    """Eq. 3: one index per uniform number, index i drawn with probability fitness(i) / sum_j fitness(j)."""
    cumulative = np.empty(len(fitness))
    total = cumulate(fitness, cumulative)
    picks = np.empty(len(uniforms), dtype=np.int64)
    for k in range(len(uniforms)):
        picks[k] = proportional_pick(cumulative, total, uniforms[k])
    return picks


@kernel
def copy_robots(target, source, start, stop):
    """Robots ``start`` .. ``stop`` - 1 of ``source`` into ``target``, element by element:
    numba's slice assignment checks for overlap and may copy through a temporary."""
    for i in range(start, stop):
        for f in range(ROBOT_FIELDS):
            target[i, f] = source[i, f]


@kernel
def crossover(child, first, second, cut, width, height):
    """One-point crossover into ``child``: the genes of ``first`` before gene ``cut`` (counted
    over the 3n genes), those of ``second`` from it on. A robot split by the cut is rebuilt."""
    split, c = cut // N_GENES, cut % N_GENES
    copy_robots(child, first, 0, split)
    copy_robots(child, second, split, len(child))
    if c != 0:  # alpha from first; beta from first only when the cut follows it
        beta = first[split, BETA] if c == 2 else second[split, BETA]
        build_robot(child[split], first[split, ALPHA], beta, second[split, FORCE], width, height)


@kernel
def uniforms_needed(p, n, generations, n_kept, n_pairs, n_mutated):
    """How many uniform numbers a search of ``generations`` generations reads."""
    return (p - 1) * n * N_GENES + (generations - 1) * (n_kept + 3 * n_pairs + 3 * n_mutated)


@kernel
def search(uniforms, model, low, span, width, height, sweep_fitness, seed, has_seed, population, threshold, max_generations, n_kept, n_pairs, n_mutated):
    """One genetic search; returns (fitness history (generations, p), index of the fittest,
    how many of ``uniforms`` it used).

    ``low``, ``span``: gene c of a robot lies in [low[c], low[c] + span[c]). ``seed``: RL's
    proposal (n, 3), which replaces the worst random member of generation 1 when
    ``has_seed`` (the paper's section 4.3). ``population`` (p, n, 9) is overwritten and ends
    as the last generation. ``n_kept``: push members kept by eq. 3 besides the sweep individual.
    """
    p, n = population.shape[0], population.shape[1]
    if len(uniforms) < uniforms_needed(p, n, max_generations, n_kept, n_pairs, n_mutated) or seed.shape[0] != n:
        raise ValueError("GA search: fewer uniform numbers than max_generations needs, or a seed of another team size")
    n_genes = N_GENES * n
    history = np.empty((max_generations, p))
    fitness = history[0]

    # Generation 1: the sweep individual, then p - 1 strategies with every gene uniform in its range.
    used = (p - 1) * n * N_GENES
    initial = uniforms[:used]
    fitness[0] = sweep_fitness
    for s in range(1, p):
        for i in range(n):
            g = initial[((s - 1) * n + i) * N_GENES :]
            build_robot(population[s, i], g[0] * span[0] + low[0], g[1] * span[1] + low[1], g[2] * span[2] + low[2], width, height)
        fitness[s] = push_fitness(population[s], model)
    if has_seed:
        worst = 1 + np.argmin(fitness[1:])
        for i in range(n):
            build_robot(population[worst, i], seed[i, 0], seed[i, 1], seed[i, 2], width, height)
        fitness[worst] = push_fitness(population[worst], model)
    generations = 1

    children = np.empty_like(population)
    fresh = np.empty(p, dtype=np.bool_)  # a child whose fitness is not known yet
    unmutated = np.empty(p - 1, dtype=np.int64)
    cumulative = np.empty(p - 1)
    n_picks = n_kept + 2 * n_pairs
    picks = np.empty(n_picks, dtype=np.int64)
    block = n_picks + n_pairs + 3 * n_mutated
    while fitness.max() < threshold and generations < max_generations:
        u = uniforms[used : used + block]
        used += block
        u_cuts, u_mutations = u[n_picks : n_picks + n_pairs], u[n_picks + n_pairs :]
        known = history[generations]

        # Eq. 3 over the push members: first the kept ones, then the parents. When the loop
        # runs, the sweep individual's fitness is 0 (C reaches the threshold), so this is
        # eq. 3 over the whole population.
        total = cumulate(fitness[1:], cumulative)
        for k in range(n_picks):
            picks[k] = 1 + proportional_pick(cumulative, total, u[k])
        known[0], fresh[0] = fitness[0], False  # the sweep individual has no genes to copy
        for k in range(n_kept):
            copy_robots(children[1 + k], population[picks[k]], 0, n)
            known[1 + k], fresh[1 + k] = fitness[picks[k]], False

        # Crossover: each pair of parents gives two children, cut at the same gene 1 .. 3n - 1.
        for k in range(n_pairs):
            mother, father = population[picks[n_kept + 2 * k]], population[picks[n_kept + 2 * k + 1]]
            cut = 1 + int(u_cuts[k] * (n_genes - 1))
            slot = 1 + n_kept + 2 * k
            crossover(children[slot], mother, father, cut, width, height)
            crossover(children[slot + 1], father, mother, cut, width, height)
            fresh[slot] = fresh[slot + 1] = True

        # Mutation: a fraction m of the push members, drawn without repeats, each get one gene
        # drawn anew in its range; only the robot owning that gene is rebuilt.
        left = p - 1
        for k in range(left):
            unmutated[k] = 1 + k
        for k in range(n_mutated):
            u_member, u_gene, u_value = u_mutations[3 * k], u_mutations[3 * k + 1], u_mutations[3 * k + 2]
            at = int(u_member * left)
            slot = unmutated[at]
            for j in range(at, left - 1):  # drawn without repeats: out of the list
                unmutated[j] = unmutated[j + 1]
            left -= 1
            gene = int(u_gene * n_genes)
            i, c = gene // N_GENES, gene % N_GENES  # robot i, its gene c
            robot = children[slot, i]
            value = low[c] + span[c] * u_value
            alpha = value if c == ALPHA else robot[ALPHA]
            beta = value if c == BETA else robot[BETA]
            force = value if c == FORCE else robot[FORCE]
            build_robot(robot, alpha, beta, force, width, height)
            fresh[slot] = True

        # Eqs. 4-5 for the new members only; the others carry their fitness over.
        for s in range(p):
            if fresh[s]:
                known[s] = push_fitness(children[s], model)
        population, children = children, population
        fitness = known
        generations += 1

    if generations % 2 == 0:  # the last generation is in the other buffer
        for s in range(1, p):
            copy_robots(children[s], population[s], 0, n)
    return history[:generations], np.argmax(fitness), used


SEARCH = Announced(search, "the GA", 8)  # 7.4-7.7 s of CPU measured
