"""The genetic algorithm of the paper's section 4.2: eq. 3 selection, eq. 4-5 fitness, the search loop."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from pushlab.core.ga import FitnessModel, GeneticSearch
from pushlab.core import ga_kernel
from pushlab.core.ga_kernel import crossover, proportional_picks

K = (0.4, 0.3, 0.05, 0.1, 0.15)


@pytest.fixture
def model(paper_config):
    return FitnessModel(paper_config.ga, 2, 120.0, 80.0)


def robots(model, *genes):
    return model.strategy(genes)


def test_eq3_selection_frequencies():
    fitness = [0.1, 0.4, 0.0, 0.2, 0.3]
    n = 100_000
    picks = proportional_picks(np.array(fitness), np.random.default_rng(4).random(n))
    freq = np.bincount(picks, minlength=5) / n
    assert freq[2] == 0.0
    assert freq == pytest.approx(np.array(fitness) / sum(fitness), abs=0.006)  # about 4 sigma


def test_eq3_all_zero_is_uniform():
    picks = proportional_picks(np.zeros(4), np.random.default_rng(4).random(40_000))
    assert np.bincount(picks, minlength=4) / 40_000 == pytest.approx([0.25] * 4, abs=0.01)


def test_eq5_two_robots_pushing_from_behind(model):
    # Both on the left side at +-2/3 of its half-length, full force straight in (+x), goal at 0 deg.
    y = 40.0 * 2 / 3
    strategy = robots(model, (math.atan2(y, -60), 0.0, 60.0), (math.atan2(-y, -60), 0.0, 60.0))
    area = 0.5 * abs((-60) * (-y) - y * (-60))  # triangle with the centre: 1600
    expected = K[0] * 1.0 + K[1] * 1.0 + K[2] * 1.0 + K[3] * area / 2400 + K[4] * 1.0
    assert model.push_fitness(strategy, 0.0, math.pi / 2) == pytest.approx(expected)
    assert expected == pytest.approx(0.9666667, abs=1e-6)


def test_eq5_pushing_away_from_the_goal_towards_an_obstacle(model):
    # r1 at the right side's centre pushes -x, r2 at the top's centre pushes -y, both F = 30.
    strategy = robots(model, (0.0, 0.0, 30.0), (math.pi / 2, 0.0, 30.0))
    net = math.hypot(30, 30)
    cos_th = -30 / net  # goal along +x
    expected = (
        K[0] * net / 120
        + K[1] * (1 + cos_th) ** 2 / 4
        + K[2] * 1.0  # no torque: both forces point through the centre
        + K[3] * (0.5 * 60 * 40) / 2400
        + K[4] * 1 / (1 + 1.0) ** 2  # the obstacle lies right along the net force
    )
    assert model.push_fitness(strategy, 0.0, math.radians(225)) == pytest.approx(expected)
    assert expected == pytest.approx(0.285355, abs=1e-6)


def test_eq5_pure_torque(model):
    # Two forces that cancel but turn the box: |F| = 0, |G| = 2 * 60 * 26.67.
    y = 40.0 * 2 / 3
    strategy = robots(model, (math.atan2(y, 60), 0.0, 60.0), (math.atan2(-y, -60), 0.0, 60.0))
    g = 2 * 60 * y / (2 * 60 * math.hypot(60, 40))
    expected = K[2] * 0.05 / g + K[4] * 1.0  # no net force: no goal term, obstacle term 1; S = 0
    assert model.push_fitness(strategy, 1.0, None) == pytest.approx(expected)


def test_eq5_stays_in_unit_interval(model):
    rng = np.random.default_rng(0)
    for _ in range(500):
        genes = [(rng.uniform(-math.pi, math.pi), rng.uniform(-0.5, 0.5), rng.uniform(30, 60)) for _ in range(2)]
        m = model.push_fitness(robots(model, *genes), rng.uniform(-3, 3), rng.uniform(-3, 3))
        assert 0.0 <= m <= 1.0


def test_eq4_sweep_fitness(model):
    assert model.sweep_fitness(True) == 10.0
    assert model.sweep_fitness(False) == 0.0


def test_polygon_area_for_three_robots(paper_config):
    model = FitnessModel(paper_config.ga, 3, 120.0, 80.0)
    corners = [math.atan2(40, 60), math.atan2(40, -60), math.atan2(-40, -60)]
    strategy = robots(model, *[(a, 0.0, 30.0) for a in corners])
    assert model.area(strategy) == pytest.approx(0.5 * 120 * 80)


@pytest.fixture
def ga(paper_config):
    return GeneticSearch(paper_config.ga, 2, 120.0, 80.0)


def test_sweep_wins_at_once_when_a_removable_obstacle_is_in_the_path(ga):
    result = ga.search(np.random.default_rng(1), goal_angle=0.3, obstacle_angle=None, sweep_ok=True)
    assert result.sweep and result.fitness == 10.0 and result.generations == 1


def test_search_improves_and_keeps_the_sweep_individual(ga):
    result = ga.search(np.random.default_rng(2), goal_angle=0.3, obstacle_angle=2.0, sweep_ok=False)
    history = result.history
    assert history.shape == (result.generations, 10)
    assert (history[:, 0] == 0.0).all()  # the sweep individual, every generation
    assert not result.sweep
    assert result.fitness == history[-1].max() >= history[0].max()
    assert result.fitness > 0.75
    genes = result.genes
    assert (-math.pi <= genes[:, 0]).all() and (genes[:, 0] <= math.pi).all()
    assert (np.abs(genes[:, 1]) <= math.radians(30) + 1e-12).all()
    assert ((30 <= genes[:, 2]) & (genes[:, 2] <= 60)).all()


def test_search_stops_at_the_threshold_or_the_cap(paper_config):
    easy = GeneticSearch(dataclasses.replace(paper_config.ga, fitness_threshold=0.1), 2, 120.0, 80.0)
    assert easy.search(np.random.default_rng(3), goal_angle=0.0, obstacle_angle=None, sweep_ok=False).generations == 1
    capped = GeneticSearch(dataclasses.replace(paper_config.ga, fitness_threshold=2.0, max_generations=7), 2, 120.0, 80.0)
    assert capped.search(np.random.default_rng(3), goal_angle=0.0, obstacle_angle=None, sweep_ok=False).generations == 7


def test_rl_proposal_replaces_the_worst_member(paper_config):
    ga = GeneticSearch(dataclasses.replace(paper_config.ga, max_generations=1), 2, 120.0, 80.0)
    y = 40.0 * 2 / 3
    proposal = ((math.atan2(y, -60), 0.0, 60.0), (math.atan2(-y, -60), 0.0, 60.0))
    plain = ga.search(np.random.default_rng(5), goal_angle=0.0, obstacle_angle=None, sweep_ok=False)
    seeded = ga.search(np.random.default_rng(5), goal_angle=0.0, obstacle_angle=None, sweep_ok=False, seed_genes=proposal)
    worst = 1 + int(np.argmin(plain.history[0][1:]))
    changed = np.flatnonzero(plain.history[0] != seeded.history[0]).tolist()
    assert changed == [worst]
    assert seeded.fitness == pytest.approx(0.9666667, abs=1e-6)
    assert seeded.genes == pytest.approx(np.array(proposal))


def test_same_rng_same_search(ga):
    a = ga.search(np.random.default_rng(8), goal_angle=1.0, obstacle_angle=-1.0, sweep_ok=False)
    b = ga.search(np.random.default_rng(8), goal_angle=1.0, obstacle_angle=-1.0, sweep_ok=False)
    assert np.array_equal(a.history, b.history) and np.array_equal(a.genes, b.genes)


@pytest.mark.parametrize("cut", range(1, 6))
def test_one_point_crossover_over_the_six_genes(ga, cut):
    mother = robots(ga.fitness, (0.1, 0.2, 31.0), (1.1, -0.3, 41.0))
    father = robots(ga.fitness, (-2.0, 0.4, 52.0), (2.5, -0.1, 58.0))
    child = np.full_like(mother, np.nan)
    crossover(child, mother, father, cut, 120.0, 80.0)
    flat = child[:, :3].ravel().tolist()
    assert flat == mother[:, :3].ravel().tolist()[:cut] + father[:, :3].ravel().tolist()[cut:]
    assert np.array_equal(child, robots(ga.fitness, *child[:, :3]))  # contact points and forces follow the genes


def test_without_mutation_the_kept_members_carry_their_fitness(paper_config):
    config = dataclasses.replace(paper_config.ga, mutation_rate=0.0, fitness_threshold=2.0, max_generations=12)
    history = GeneticSearch(config, 2, 120.0, 80.0).search(
        np.random.default_rng(6), goal_angle=0.5, obstacle_angle=None, sweep_ok=False
    ).history
    kept = config.n_kept  # slots 0 .. kept - 1: the sweep individual, then eq. 3 picks
    for before, after in zip(history, history[1:]):
        assert set(after[1:kept]) <= set(before[1:])
    assert len({tuple(h) for h in history}) > 1  # crossover keeps making new members


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.MT19937, np.random.Philox])
@pytest.mark.parametrize("threshold, cap, sweep_ok", [(2.0, 7, False), (0.5, 30, False), (2.0, 30, True)])
def test_the_search_leaves_the_generator_where_drawing_as_it_went_would(paper_config, bits, threshold, cap, sweep_ok):
    config = dataclasses.replace(paper_config.ga, fitness_threshold=threshold, max_generations=cap)
    ga = GeneticSearch(config, 2, 120.0, 80.0)
    rng, twin = np.random.Generator(bits(9)), np.random.Generator(bits(9))
    rng.integers(0, 10), twin.integers(0, 10)  # a buffered 32-bit half, which must survive
    result = ga.search(rng, goal_angle=0.3, obstacle_angle=None, sweep_ok=sweep_ok)
    p, n_mutated = config.population, int(round(config.mutation_rate * config.population))
    block = (ga.n_kept + 2 * ga.n_pairs) + ga.n_pairs + 3 * n_mutated
    drawn = twin.random((p - 1) * 2 * 3 + (result.generations - 1) * block)
    assert 1 <= result.generations <= cap and (result.generations < cap) == (threshold < 1 or sweep_ok)
    as_text = lambda g: json.dumps(g.bit_generator.state, default=np.ndarray.tolist)  # noqa: E731  (MT19937 holds an array)
    assert as_text(rng) == as_text(twin)
    assert rng.random(3).tolist() == twin.random(3).tolist() and rng.integers(0, 10, 4).tolist() == twin.integers(0, 10, 4).tolist()
    # The genes of generation 1 are the first numbers drawn, scaled into their ranges.
    population = np.empty((p, 2, 9))
    model = ga.fitness
    ga_kernel.search(
        drawn, model.terms(0.3, None), ga.low, ga.span, 120.0, 80.0, 0.0, np.zeros((2, 3)), False, population, 2.0, 1,
        ga.n_kept, ga.n_pairs, ga.n_mutated,
    )  # fmt: skip
    assert population[1:, :, :3].ravel() == pytest.approx(drawn[: (p - 1) * 6] * np.tile(ga.span, (p - 1) * 2) + np.tile(ga.low, (p - 1) * 2))
