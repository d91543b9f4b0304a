"""Action sets and conflicts of the paper's Fig. 4 (docs/paper.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pushlab.core.actions import ActionSet, contact_point


@pytest.fixture
def actions(paper_config):
    return ActionSet(paper_config.actions, 120.0, 80.0)


def test_default_set_has_24_pushes_at_12_points(actions):
    assert actions.n_push == 24 and actions.size == 26
    assert (actions.sweep, actions.hold) == (24, 25)
    assert len({(round(x, 6), round(y, 6)) for x, y in actions.contact_xy}) == 12
    assert sorted({p.force for p in actions.pushes}) == [30.0, 60.0]
    side_centres = sorted(round(math.degrees(actions.pushes[2 * loc].alpha)) % 360 for loc in (1, 4, 7, 10))
    assert side_centres == [0, 90, 180, 270]
    # Points at +-2/3 of the half-length: on the right side y = +-26.67.
    assert sorted(round(y, 2) for x, y in actions.contact_xy if x == 60.0) == [-26.67, 0.0, 26.67]


def test_action_names_say_side_point_and_force(actions, paper_config):
    names = actions.names()
    assert len(names) == actions.size and len(set(names)) == actions.size
    assert names[:3] == ("right -0.67 low", "right -0.67 high", "right mid low")
    assert names[-2:] == ("sweep", "hold")
    for k, p in enumerate(actions.pushes):  # the name's side is where the push's contact point is
        x, y = actions.contact_xy[p.location]
        side = "right" if x == 60.0 else "left" if x == -60.0 else "top" if y == 40.0 else "bottom"
        assert names[k].split()[0] == side and names[k].endswith("low" if p.force == 30.0 else "high")
    three = dataclasses.replace(paper_config.actions, forces=(20.0, 40.0, 60.0), betas_deg=(-30.0, 0.0))
    assert ActionSet(three, 120.0, 80.0).names()[:2] == ("right -0.67 F20 -30°", "right -0.67 F40 -30°")


def test_contact_point_lands_on_the_outline(actions):
    for push in actions.pushes:
        px, py, nx, ny = contact_point(push.alpha, 120.0, 80.0)
        assert (px, py) == pytest.approx(tuple(actions.contact_xy[push.location]))
        on_side = math.isclose(abs(px), 60.0) or math.isclose(abs(py), 40.0)
        assert on_side
        # The inward normal points into the box.
        assert px * nx + py * ny < 0
    assert contact_point(math.atan2(40, 60) - 1e-9, 120, 80)[2:] == (-1.0, 0.0)
    assert contact_point(math.atan2(40, 60) + 1e-9, 120, 80)[2:] == (0.0, -1.0)


def test_location_exclusion_removes_both_forces_at_a_taken_point(actions):
    taken = 5
    mask = actions.available((taken,), sweep_ok=True)
    location = actions.pushes[taken].location
    excluded = [a for a in range(actions.n_push) if not mask[a]]
    assert excluded == [a for a in range(actions.n_push) if actions.pushes[a].location == location]
    assert len(excluded) == 2
    assert not mask[actions.sweep] and not mask[actions.hold]


def test_exact_exclusion_removes_only_the_same_action(paper_config):
    actions = ActionSet(dataclasses.replace(paper_config.actions, exclusion="exact"), 120.0, 80.0)
    mask = actions.available((5,), sweep_ok=False)
    assert np.flatnonzero(~mask[: actions.n_push]).tolist() == [5]


def test_sweep_only_first_and_hold_only_after_sweep(actions):
    first = actions.available((), sweep_ok=True)
    assert first[actions.sweep] and not first[actions.hold] and first[: actions.n_push].all()
    assert not actions.available((), sweep_ok=False)[actions.sweep]
    after_sweep = actions.available((actions.sweep,), sweep_ok=True)
    assert np.flatnonzero(after_sweep).tolist() == [actions.hold]
    assert np.flatnonzero(actions.available((actions.sweep, actions.hold), True)).tolist() == [actions.hold]


def test_nearest_snaps_to_the_closest_available_push(actions):
    right_centre_high = next(a for a, p in enumerate(actions.pushes) if p.location == 1 and p.force == 60.0)
    free = actions.available((), False)
    assert actions.nearest(0.05, 0.0, 55.0, free) == right_centre_high
    # With the right side's centre taken, the next nearest point on that side wins.
    taken = actions.available((right_centre_high,), False)
    snapped = actions.pushes[actions.nearest(0.05, 0.0, 55.0, taken)]
    assert snapped.location == 2 and snapped.force == 60.0
