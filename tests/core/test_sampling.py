"""Boltzmann selection (paper section 4.1) and the random streams."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pushlab.core.sampling import StepStreams, UniformStream, boltzmann_draw, boltzmann_probabilities


def test_probabilities_match_the_formula():
    q, tau = [1.0, 0.5, -math.inf, 0.0, 2.0], 0.7
    denominator = sum(math.exp(x / tau) for x in q if x != -math.inf)
    expected = [0.0 if x == -math.inf else math.exp(x / tau) / denominator for x in q]
    assert boltzmann_probabilities(q, tau) == pytest.approx(expected, rel=1e-12)


def test_small_tau_does_not_overflow():
    p = boltzmann_probabilities([1000.0, 999.0, 0.0], 0.02)
    assert p == pytest.approx([1.0 - math.exp(-50), math.exp(-50), 0.0], rel=1e-9, abs=1e-300)


def test_draw_frequencies_match_the_probabilities():
    q, tau = [1.0, 0.5, -math.inf, 0.0, 2.0], 0.7
    stream = UniformStream(np.random.default_rng(123))
    n = 200_000
    counts = np.bincount([boltzmann_draw(q, tau, stream.next()) for _ in range(n)], minlength=len(q))
    expected = np.array(boltzmann_probabilities(q, tau)) * n
    assert counts[2] == 0
    live = expected > 0
    chi2 = float(((counts[live] - expected[live]) ** 2 / expected[live]).sum())
    assert chi2 < 16.3  # chi-square, 3 degrees of freedom, p = 0.001


def test_draw_at_the_edges():
    q = [0.0, -math.inf, 0.0]
    assert boltzmann_draw(q, 1.0, 0.0) == 0
    assert boltzmann_draw(q, 1.0, 0.4999) == 0
    assert boltzmann_draw(q, 1.0, 0.5001) == 2
    assert boltzmann_draw(q, 1.0, math.nextafter(1.0, 0.0)) == 2


def test_uniform_stream_is_a_function_of_the_seed_across_blocks():
    a, b = UniformStream(np.random.default_rng(5), block=7), UniformStream(np.random.default_rng(5), block=7)
    xs = [a.next() for _ in range(50)]
    assert xs == [b.next() for _ in range(50)]
    assert len(set(xs)) == 50 and all(0.0 <= x < 1.0 for x in xs)


def test_step_streams_depend_only_on_the_step():
    streams = StepStreams(np.random.SeedSequence(9))
    at_3 = streams.at(3).random(4)
    streams.at(4).random(100)
    assert np.array_equal(streams.at(3).random(4), at_3)
    assert not np.array_equal(streams.at(4).random(4), at_3)
    other_seed = StepStreams(np.random.SeedSequence(10))
    assert not np.array_equal(other_seed.at(3).random(4), at_3)
