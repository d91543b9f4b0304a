"""The lighting x noise sweep (vision/accuracy.py): where detection starts to fail."""

from __future__ import annotations

import math

import numpy as np

from pushlab.vision.accuracy import Score, random_scene, score, sweep
from pushlab.vision.detector import Detections


def test_sweep_passes_in_good_light_and_reports_where_it_fails(profile):
    rows = sweep(profile, gains=(1.0, 0.5, 0.2), noises=(4, 16), scenes=4, seed=2)
    table = {(r["gain"], r["noise_sigma"]): r for r in rows}
    assert len(rows) == 6 and all(r["scenes"] == 4 for r in rows)
    for condition in ((1.0, 4), (1.0, 16), (0.5, 4)):
        r = table[condition]
        assert r["passed"] == 4 and r["kinds_right"] and r["missed"] == r["phantoms"] == 0, r
        assert r["worst_position_error"] < 0.3 and r["worst_angle_error_deg"] < 0.5
    # At a fifth of the light the markers fall below the value threshold: nothing is found.
    dark = table[(0.2, 4)]
    assert dark["passed"] == 0 and dark["missed"] > 0 and dark["worst_position_error"] == math.inf
    # Half the light and noise 16: the small blocks' shapes start to fail.
    assert table[(0.5, 16)]["passed"] < 4


def test_score_counts_missed_and_phantom_blobs():
    scene = random_scene(np.random.default_rng(0))
    nothing = score(scene, Detections(None, problem="no box visible"))
    assert nothing.position_error == math.inf and not nothing.passed
    assert nothing.missed == len(scene.robots) + len(scene.view.obstacles) and nothing.phantoms == 0
    assert not nothing.kinds_right
    assert Score(0.5, 0.5, True, 0, 0).passed and not Score(1.5, 0.5, True, 0, 0).passed


def test_random_scenes_are_reproducible_and_bodies_do_not_overlap():
    a, b = random_scene(np.random.default_rng(5)), random_scene(np.random.default_rng(5))
    assert a == b and a != random_scene(np.random.default_rng(6))
    obstacles = a.view.obstacles
    for i, p in enumerate(obstacles):
        for q in obstacles[i + 1 :]:
            assert math.hypot(p.x - q.x, p.y - q.y) > 10
    assert a.view.box.width == 120 and len(a.robots) == 2
    assert [o.kind for o in obstacles] == ["fixed", "removable", "fixed", "removable", "fixed"]
